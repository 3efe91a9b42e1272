"""Rest and SRDF reference poses: a learned pair that calls a free pose colliding is refitted with
samples near it, or the build reports the pose; a pose whose meshes collide is reported as such.

The case: g1's torso vs its left shoulder-yaw link over (shoulder pitch, shoulder roll), the yaw
held at 0.5 rad. At the rest pose the meshes are ~13 mm apart and the collision surface is ~0.07 rad
away in joint space, about what a small dataset's conservative offset costs. Every clearance and
collision below is measured with coal (the exact mesh oracle), not taken from the build.
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.build import ReferencePoseWarning, build_model
from hybrid_collision.config import load_config
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.learning import pair_from_config
from hybrid_collision.srdf import pose_configuration, read_group_states, robot_srdf_path

PITCH, ROLL, YAW = "left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint"
#: Poses over (pitch, roll): meshes intersecting; ~1 mm apart (0.008 rad from the surface:
#: below any offset a small dataset gets); beyond the pitch limit (2.6704).
CROSSED, CLOSE, BEYOND = (-0.05, -0.3), (-0.0116, -0.065), (2.9, 0.0)

SRDF = """<?xml version="1.0"?>
<robot name="g1">
  <group name="left_arm"><joint name="{pitch}"/><joint name="{roll}"/></group>
  <group_state name="crossed" group="left_arm">
    <joint name="root_joint" value="0 0 0.8 0 0 0 1"/>
    <joint name="{pitch}" value="{crossed[0]}"/><joint name="{roll}" value="{crossed[1]}"/>
  </group_state>
  <group_state name="close" group="left_arm">
    <joint name="{pitch}" value="{close[0]}"/><joint name="{roll}" value="{close[1]}"/>
  </group_state>
  <group_state name="beyond" group="left_arm">
    <joint name="{pitch}" value="{beyond[0]}"/><joint name="{roll}" value="{beyond[1]}"/>
  </group_state>
</robot>
"""

TOML = """
format_version = 1
name = "g1_shoulder_rest"

[robot]
urdf = "{urdf}"
srdf = "{srdf}"
package_dirs = ["{share}"]

[[joint_space_pairs]]
bodies_a = ["torso_link"]
bodies_b = ["left_shoulder_yaw_link"]
joints = ["{pitch}", "{roll}"]
fixed_joints = ["{yaw}"]
q_rest = {{ {yaw} = 0.5 }}
n_random = 3000
n_surface = 600
grid = 30

[joint_space_pairs.approximator]
method = "mlp"
hidden = [8]
max_iter = 300
refine_rounds = 0
tune_iter = 200
calibration = {{ search = false }}
"""


def _erd(name: str):
    import example_robot_data as erd

    return erd.robots_loader.ROBOTS[name]


@pytest.fixture(scope="module")
def g1_config(tmp_path_factory) -> Path:
    loader = _erd("g1")
    from example_robot_data.robots_loader import getModelPath

    description = f"{loader.path}/{loader.urdf_subpath}/{loader.urdf_filename}"
    model_path = Path(getModelPath(description))
    folder = tmp_path_factory.mktemp("g1_rest")
    srdf = folder / "g1.srdf"
    srdf.write_text(SRDF.format(pitch=PITCH, roll=ROLL, crossed=CROSSED, close=CLOSE, beyond=BEYOND))
    path = folder / "g1.toml"
    path.write_text(TOML.format(urdf=model_path / description, srdf=srdf, share=model_path.resolve().parent.parent,
                                pitch=PITCH, roll=ROLL, yaw=YAW))
    return path


@pytest.fixture(scope="module")
def oracle(g1_config):
    config = load_config(g1_config)
    return CollisionOracle(pair_from_config(config.robot.load(), config.joint_space_pairs[0]))


@pytest.fixture(scope="module")
def fixed_model(g1_config):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = build_model(load_config(g1_config), pose_rounds=3)
    return model, [w for w in caught if issubclass(w.category, ReferencePoseWarning)]


def _entries(model) -> dict:
    (pair,) = model.info["pairs"].values()
    return {e["pose"]: e for e in pair["reference_poses"]}


def _full_q(model, qr) -> np.ndarray:
    q = np.zeros(model.robot.nq)
    q[model.robot.joint_index(YAW)] = 0.5
    q[[model.robot.joint_index(PITCH), model.robot.joint_index(ROLL)]] = qr
    return q


def test_the_premises_hold_with_coal(oracle):
    clearance = oracle.distance(np.array([[0.0, 0.0], CLOSE]))
    assert 0.005 < clearance[0] < 0.02  # the rest pose: free, a few mm
    assert 0.0 < clearance[1] < 0.002  # "close": free, about a millimetre
    assert oracle.in_collision(np.array([CROSSED]))[0]  # "crossed": the meshes intersect


def test_build_json_reports_the_rest_pose_called_colliding_without_rounds(g1_config, tmp_path, oracle, capsys):
    from hybrid_collision.cli import main

    out = tmp_path / "model.npz"
    assert main(["build", str(g1_config), "-o", str(out), "--json", "--pose-rounds", "0"]) == 0
    report = json.loads(capsys.readouterr().out)
    listed = {e["pose"]: e for e in report["reference_pose_warnings"]}
    assert set(listed) == {"q_rest", "close", "crossed"}
    assert listed["q_rest"]["status"] == "called_colliding" and "n_surface" in listed["q_rest"]["advice"]
    assert listed["q_rest"]["clearance"] == pytest.approx(float(oracle.distance(np.zeros((1, 2)))[0]))
    # before any fix, the built model itself reads the rest pose as colliding
    model = hc.load_model(str(out), backend="numpy")
    assert model.evaluate(_full_q(model, [0.0, 0.0]), jacobians=False).distances[-1] <= 0.0


def test_the_rest_pose_is_free_after_the_fix_and_the_fit_stays_conservative(fixed_model, oracle):
    model, _ = fixed_model
    rest = _entries(model)["q_rest"]
    assert rest["status"] == "fixed" and rest["value_before"] <= 0.0 < rest["value"]
    assert model.evaluate(_full_q(model, [0.0, 0.0]), jacobians=False).distances[-1] > 0.0
    (pair,) = model.info["pairs"].values()
    assert pair["false_negatives"] == 0 and pair["pose_rounds"] >= 1 and pair["pose_samples"]["surface"] > 0
    # no colliding configuration predicted free: coal on random configurations of the box
    rng = np.random.default_rng(7)
    qr = oracle.pair.uniform(3000, rng)
    colliding = oracle.in_collision(qr)
    q = np.array([_full_q(model, x) for x in qr[colliding]])
    assert colliding.sum() > 100
    assert np.count_nonzero(model.evaluate(q, jacobians=False).distances[:, -1] > 0.0) == 0


def test_a_pose_left_colliding_after_the_rounds_is_reported_with_its_clearance(fixed_model, oracle):
    model, caught = fixed_model
    close = _entries(model)["close"]
    assert close["status"] == "called_colliding" and close["value"] <= 0.0
    assert close["clearance"] == pytest.approx(float(oracle.distance(np.array([CLOSE]))[0]))
    assert "reduce d0/ke" in close["advice"] and "known-close" in close["advice"]
    assert close in model.info["reference_pose_warnings"]
    assert any("'close'" in str(w.message) and "mm apart" in str(w.message) for w in caught)


def test_a_reference_pose_in_real_collision_is_the_robots_and_is_not_fixed(fixed_model):
    model, caught = fixed_model
    entries = _entries(model)
    crossed = entries["crossed"]
    assert crossed["status"] == "in_collision" and crossed["clearance"] == 0.0
    assert any("robot's own reference pose is in collision" in n for n in crossed["notes"])
    assert any("root_joint" in n and "ignored" in n for n in crossed["notes"])
    assert any("'crossed'" in str(w.message) and "URDF" in str(w.message) for w in caught)
    beyond = entries["beyond"]
    assert beyond["status"] == "outside_box" and beyond["value"] is None
    assert beyond not in model.info["reference_pose_warnings"]


# ------------------------------------------------------------------------ the SRDF reader
@pytest.mark.parametrize("robot, states", [
    ("talos", {"half_sitting": {"arm_left_4_joint": -0.525366, "leg_left_4_joint": 0.859395}}),
    ("panda", {"default": {"panda_joint4": -2.35619, "panda_joint6": 1.5707}}),
    ("solo12", {"standing": {"FL_HAA": 0.1, "HR_KFE": 1.6}, "straight_standing": {"FL_HAA": 0.0}}),
])
def test_the_srdf_reader_on_example_robot_data(robot, states):
    loader = _erd(robot)()
    read = {s.name: s for s in read_group_states(loader.srdf_path)}
    assert set(read) == set(states)
    for name, values in states.items():
        for joint, value in values.items():
            assert read[name].values[joint] == (value,)
    # the same file as the robot's, and mapped onto its fixed-base q
    r = hc.load_robot(robot)
    assert Path(robot_srdf_path(r)).resolve() == Path(loader.srdf_path).resolve()
    rest = np.full(r.nq, 0.0)
    name = next(iter(states))
    q, ignored = pose_configuration(read[name], r, rest)
    for joint, value in states[name].items():
        assert q[r.joint_index(joint)] == value
    named = set(read[name].values)
    assert ignored == [j for j in read[name].values if j not in r.joint_names]
    assert all(q[r.joint_index(j)] == 0.0 for j in r.joint_names if j not in named)
    # Pinocchio's own reader of the reference posture agrees on the named joints
    import pinocchio as pin

    full = loader.robot.model
    pin.loadReferenceConfigurations(full, loader.srdf_path, False)
    ref = full.referenceConfigurations[name]
    for joint in named & set(r.joint_names):
        j = full.getJointId(joint)
        assert ref[full.joints[j].idx_q] == pytest.approx(q[r.joint_index(joint)])


def test_solo12_pose_ignores_the_floating_base_only():
    r = hc.load_robot("solo12")
    (standing,) = [s for s in read_group_states(robot_srdf_path(r)) if s.name == "standing"]
    _, ignored = pose_configuration(standing, r, np.zeros(r.nq))
    assert ignored == ["root_joint"]


@pytest.mark.parametrize("text, match", [
    ("<robot><group_state name='a'><joint name='j' value='1'/></robot>", r"could not read SRDF .*bad\.srdf"),
    ("<robot><group_state><joint name='j' value='1'/></group_state></robot>", r"bad\.srdf.*has no name"),
    ("<robot><group_state name='a'><joint name='j'/></group_state></robot>", r"bad\.srdf.*'a', joint 'j' has no value"),
    ("<robot><group_state name='a'><joint name='j' value='up'/></group_state></robot>", r"bad\.srdf.*not numbers"),
    ("<robot><group_state name='a'><joint name='j' value='1'/><joint name='j' value='2'/></group_state></robot>",
     r"bad\.srdf.*names joint 'j' twice"),
])
def test_a_malformed_srdf_is_an_error_naming_the_file(tmp_path, text, match):
    path = tmp_path / "bad.srdf"
    path.write_text(text)
    with pytest.raises(hc.RobotError, match=match):
        read_group_states(path)


def test_a_robot_joint_given_several_values_is_an_error(tmp_path):
    path = tmp_path / "two.srdf"
    path.write_text("<robot><group_state name='s'><joint name='FL_HAA' value='0 1'/></group_state></robot>")
    (state,) = read_group_states(path)
    r = hc.load_robot("solo12")
    with pytest.raises(hc.RobotError, match=r"two\.srdf.*'s' gives joint 'FL_HAA' 2 values"):
        pose_configuration(state, r, np.zeros(r.nq))


@pytest.mark.slow
def test_g1_zero_pose_of_the_3d_shoulder_pair_is_sampled_and_reported():
    """The issue's case: g1's zero pose, 8.6 mm between torso and shoulder, over the 3 shoulder
    joints. The surface is 0.055 rad away in joint space; a small dataset's offset exceeds that, so
    the rounds raise the model value there but the build has to report the pose."""
    from hybrid_collision.config import parse_config

    config = parse_config({
        "format_version": 1, "name": "g1_shoulder", "robot": {"example_robot_data": "g1"},
        "joint_space_pairs": [{
            "bodies_a": ["torso_link"], "bodies_b": ["left_shoulder_yaw_link"], "joints": [PITCH, ROLL, YAW],
            "n_random": 3000, "n_surface": 600, "grid": 15,
            "approximator": {"method": "mlp", "hidden": [8], "max_iter": 300, "refine_rounds": 0, "tune_iter": 200,
                             "calibration": {"search": False}},
        }],
    })
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReferencePoseWarning)
        model = build_model(config, pose_rounds=2)
    rest = _entries(model)["q_rest"]
    pair = CollisionOracle(pair_from_config(model.robot, config.joint_space_pairs[0]))
    assert rest["clearance"] == pytest.approx(float(pair.distance(np.zeros((1, 3)))[0]))
    assert 0.008 < rest["clearance"] < 0.009
    assert rest["value_before"] <= 0.0 and rest["value"] >= rest["value_before"]
    (info,) = model.info["pairs"].values()
    assert info["false_negatives"] == 0
    if rest["status"] == "called_colliding":
        assert rest in model.info["reference_pose_warnings"] and "n_surface" in rest["advice"]
    else:
        assert rest["status"] == "fixed" and rest["value"] > 0.0
