"""Continuous and mimic joints (issue 22): q holds one angle per continuous joint, mimic joints follow
their leader. References are independent of the code under test: Pinocchio models built straight from
the URDF (continuous joints as (cos, sin), every mimic joint an ordinary joint set by hand from the
URDF's multiplier and offset), coal distances, finite differences and the compiled C."""

from __future__ import annotations

import textwrap
import warnings

import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.build import build_capsule_model
from hybrid_collision.codegen.kinematics import SymbolicKinematics
from hybrid_collision.config import parse_config
from hybrid_collision.jointspace.pair import JointSpacePair

#: A small tree: an unaligned continuous joint, a revolute joint, a prismatic leader with a mimic
#: follower (multiplier 2, offset 0.01) and a revolute follower of that follower (−1.5, 0.2).
KINDS_URDF = """\
<robot name="kinds">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.03" length="0.5"/></geometry></collision></link>
  <link name="wrist"><collision><geometry><sphere radius="0.04"/></geometry></collision></link>
  <link name="finger_a"><collision><origin xyz="0 0 0.03"/><geometry><box size="0.01 0.02 0.06"/></geometry></collision></link>
  <link name="finger_b"><collision><origin xyz="0 0 0.03"/><geometry><box size="0.01 0.02 0.06"/></geometry></collision></link>
  <link name="finger_c"><collision><origin xyz="0.02 0 0.05"/><geometry><box size="0.01 0.02 0.06"/></geometry></collision></link>
  <joint name="spin" type="continuous"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.05" rpy="0.1 0.2 0.3"/><axis xyz="0.6 0 0.8"/></joint>
  <joint name="elbow" type="revolute"><parent link="arm"/><child link="wrist"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="grip" type="prismatic"><parent link="wrist"/><child link="finger_a"/>
    <origin xyz="0 0.03 0.04"/><axis xyz="1 0 0"/><limit lower="0" upper="0.05" effort="1" velocity="1"/></joint>
  <joint name="grip_mirror" type="prismatic"><parent link="wrist"/><child link="finger_b"/>
    <origin xyz="0 -0.03 0.04"/><axis xyz="-1 0 0"/><limit lower="0" upper="0.2" effort="1" velocity="1"/>
    <mimic joint="grip" multiplier="2" offset="0.01"/></joint>
  <joint name="grip_twist" type="revolute"><parent link="wrist"/><child link="finger_c"/>
    <origin xyz="0 0 0.05" rpy="0 0.4 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="grip_mirror" multiplier="-1.5" offset="0.2"/></joint>
</robot>
"""


def _kinds_reference_q(ref: pin.Model, q: np.ndarray) -> np.ndarray:
    """q (spin, elbow, grip) → the URDF model's own q: spin as (cos, sin), the followers from the
    URDF's numbers: grip_mirror = 2 grip + 0.01, grip_twist = −1.5 grip_mirror + 0.2."""
    spin, elbow, grip = q
    mirror = 2.0 * grip + 0.01
    values = {"spin": (np.cos(spin), np.sin(spin)), "elbow": (elbow,), "grip": (grip,), "grip_mirror": (mirror,),
              "grip_twist": (-1.5 * mirror + 0.2,)}
    out = np.zeros(ref.nq)
    for name, value in values.items():
        joint = ref.joints[ref.getJointId(name)]
        out[joint.idx_q:joint.idx_q + joint.nq] = value
    return out


@pytest.fixture(scope="module")
def kinds(tmp_path_factory):
    path = tmp_path_factory.mktemp("kinds") / "kinds.urdf"
    path.write_text(KINDS_URDF)
    return hc.load_robot(urdf=path), pin.buildModelFromUrdf(str(path))


@pytest.fixture(scope="module")
def panda():
    return hc.load_robot("panda")


def _frame_fd_jacobian(place, q: np.ndarray, fid: int, h: float = 1e-7) -> np.ndarray:
    """Central finite differences (6 × n, LOCAL_WORLD_ALIGNED) of frame ``fid``'s placement ``place(q, fid)``."""
    cols = []
    for e in np.eye(len(q)):
        plus, minus = place(q + h * e, fid), place(q - h * e, fid)
        lin = (plus.translation - minus.translation) / (2 * h)
        ang = pin.log3(plus.rotation @ minus.rotation.T) / (2 * h)
        cols.append(np.r_[lin, ang])
    return np.column_stack(cols)


def test_kinds_robot_layout(kinds):
    robot, _ = kinds
    assert robot.joint_names == ["spin", "elbow", "grip"]
    assert robot.nq == 3 and robot.full_nq == 6
    assert robot.continuous_joints == ("spin",)
    assert robot.joint_kind("spin") == "revolute" and robot.joint_limits("spin") == (-np.pi, np.pi)
    mimic = {m.follower: (m.leader, m.multiplier, m.offset) for m in robot.mimic_joints}
    assert mimic == {"grip_mirror": ("grip", 2.0, 0.01), "grip_twist": ("grip", -3.0, -1.5 * 0.01 + 0.2)}
    with pytest.raises(hc.RobotError, match=r"'grip_mirror'.*follows 'grip'.*use 'grip'"):
        robot.joint_index("grip_mirror")
    assert robot.joints_between(["base"], ["finger_c"]) == ["spin", "elbow", "grip"]
    assert robot.joints_between(["finger_a"], ["finger_b"]) == ["grip"]


def test_kinds_kinematics_match_the_urdf_model(kinds):
    """Frames of the rewritten model = frames of the URDF's own model with the followers set by hand;
    Jacobians = finite differences of the URDF model's frames through the mimic relations; the
    symbolic kinematics of the code generator agree."""
    robot, ref = kinds
    model, data, ref_data = robot.model, robot.model.createData(), ref.createData()
    f = SymbolicKinematics(model).frames_function(list(range(model.nframes)))

    def ref_place(q, fid):
        pin.framesForwardKinematics(ref, ref_data, _kinds_reference_q(ref, q))
        return pin.SE3(ref_data.oMf[fid])

    rng = np.random.default_rng(0)
    for q in rng.uniform([-9, -2, 0], [9, 2, 0.05], (6, 3)):
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        out = f(q)
        for fid in range(model.nframes):
            want = ref_place(q, fid)
            assert model.frames[fid].name == ref.frames[fid].name
            np.testing.assert_allclose(data.oMf[fid].homogeneous, want.homogeneous, atol=1e-12)
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(jac, _frame_fd_jacobian(ref_place, q, fid), atol=1e-6)
            np.testing.assert_allclose(np.array(out[3 * fid]), want.rotation, atol=1e-12)
            np.testing.assert_allclose(np.array(out[3 * fid + 1]).ravel(), want.translation, atol=1e-12)
            np.testing.assert_allclose(np.array(out[3 * fid + 2]), jac, atol=1e-12)


def test_full_length_q(kinds, panda):
    robot, ref = kinds
    q = np.array([[2.5, -0.3, 0.02], [-3.0, 1.0, 0.04]])
    full = np.array([_kinds_reference_q(ref, x) for x in q])
    np.testing.assert_allclose(robot.actuated_q(full), q, atol=1e-15)
    np.testing.assert_array_equal(robot.actuated_q(q), q)
    with pytest.raises(hc.InputError, match=r"3.*6"):
        robot.actuated_q(np.zeros(4))
    bad = full[0].copy()
    bad[:2] = (0.5, 0.5)
    with pytest.raises(hc.InputError, match=r"continuous joint 'spin'.*normalise"):
        robot.actuated_q(bad)
    # panda: the loaded model's 9 values, the follower's own value not read
    qp = np.linspace(-0.5, 0.5, 8)
    qp[7] = 0.02
    np.testing.assert_array_equal(panda.actuated_q(np.r_[qp, 0.03]), qp)


def test_panda_finger_follows_its_leader(panda):
    assert panda.nq == 8 and "panda_finger_joint2" not in panda.joint_names
    assert [(m.follower, m.leader, m.multiplier, m.offset) for m in panda.mimic_joints] == [
        ("panda_finger_joint2", "panda_finger_joint1", 1.0, 0.0)]
    ref = pin.buildModelFromUrdf(erd.robots_loader.loader("panda").df_path)
    model, data, ref_data = panda.model, panda.model.createData(), ref.createData()

    def ref_place(q, fid):
        pin.framesForwardKinematics(ref, ref_data, np.r_[q, q[7]])
        return pin.SE3(ref_data.oMf[fid])

    q = np.random.default_rng(1).uniform(panda.lower_limits, panda.upper_limits)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for name in ("panda_leftfinger", "panda_rightfinger", "panda_hand"):
        fid = model.getFrameId(name)
        np.testing.assert_allclose(data.oMf[fid].homogeneous, ref_place(q, fid).homogeneous, atol=1e-12)
        jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac, _frame_fd_jacobian(ref_place, q, fid), atol=1e-6)
    assert np.any(pin.getFrameJacobian(model, data, model.getFrameId("panda_rightfinger"),
                                       pin.LOCAL_WORLD_ALIGNED)[:, 7] != 0)


PANDA_CAPSULES_TOML = """
format_version = 1
name = "panda fingers"
[robot]
example_robot_data = "panda"
[controller.capsule]
d0 = 0.05
ke = 60.0
kv = 0.0
[capsules.panda_leftfinger]
a = [0.0, 0.01, 0.01]
b = [0.0, 0.01, 0.05]
radius = 0.008
[capsules.panda_rightfinger]
a = [0.0, -0.01, 0.01]
b = [0.0, -0.01, 0.05]
radius = 0.008
[capsules.panda_link3]
a = [0.0, 0.0, -0.15]
b = [0.0, 0.0, 0.0]
radius = 0.06
[[capsule_pairs]]
a = "panda_leftfinger"
b = "panda_rightfinger"
[[capsule_pairs]]
a = "panda_link3"
b = "panda_rightfinger"
"""


@pytest.fixture(scope="module")
def panda_fingers(panda):
    import tomllib

    config = parse_config(tomllib.loads(PANDA_CAPSULES_TOML))
    return config, build_capsule_model(config, panda)


def _coal_capsule(capsule: dict, placement: pin.SE3):
    """A coal capsule (axis z, centred) and its world transform for a capsule ``a``–``b`` given in a frame."""
    import coal

    a, b = np.asarray(capsule["a"], float), np.asarray(capsule["b"], float)
    axis = (b - a) / np.linalg.norm(b - a)
    z = np.array([0.0, 0.0, 1.0])
    rot = pin.exp3(np.cross(z, axis) / max(np.linalg.norm(np.cross(z, axis)), 1e-300)
                   * np.arccos(np.clip(z @ axis, -1, 1))) if not np.allclose(axis, z) else np.eye(3)
    local = pin.SE3(rot, 0.5 * (a + b))
    world = placement * local
    return coal.Capsule(capsule["radius"], float(np.linalg.norm(b - a))), coal.Transform3s(world.rotation,
                                                                                           world.translation)


def test_capsule_rows_at_the_followers_true_pose(panda, panda_fingers):
    """Row distances = coal's capsule distances with the capsules placed by the URDF's own model
    (finger 2 set to finger 1 by hand); Jacobians = finite differences (the leader column carries
    the follower's motion)."""
    import tomllib

    import coal

    _, model = panda_fingers
    table = tomllib.loads(PANDA_CAPSULES_TOML)["capsules"]
    ref = pin.buildModelFromUrdf(erd.robots_loader.loader("panda").df_path)
    ref_data = ref.createData()
    rng = np.random.default_rng(2)
    qs = rng.uniform(panda.lower_limits, panda.upper_limits, (40, 8))
    out = model.evaluate(qs)
    assert out.pair_names == ["panda_leftfinger:panda_rightfinger", "panda_link3:panda_rightfinger"]
    checked = 0
    for q, d in zip(qs, out.distances):
        pin.framesForwardKinematics(ref, ref_data, np.r_[q, q[7]])
        for k, (a, b) in enumerate([("panda_leftfinger", "panda_rightfinger"), ("panda_link3", "panda_rightfinger")]):
            ga, ta = _coal_capsule(table[a], ref_data.oMf[ref.getFrameId(a)])
            gb, tb = _coal_capsule(table[b], ref_data.oMf[ref.getFrameId(b)])
            res = coal.DistanceResult()
            dist = coal.distance(ga, ta, gb, tb, coal.DistanceRequest(), res)
            if dist > 1e-6:
                np.testing.assert_allclose(d[k], dist, atol=1e-9)
                checked += 1
    assert checked >= 40
    q = qs[0]
    h = 1e-6
    fd = np.column_stack([(model.evaluate(q + h * e).distances - model.evaluate(q - h * e).distances) / (2 * h)
                          for e in np.eye(8)])
    np.testing.assert_allclose(model.evaluate(q).jacobians, fd, atol=1e-6)
    assert abs(fd[0, 7]) > 0.5  # both fingers move apart with the leader: d(distance)/d(finger1) ≈ 2


def test_generated_c_with_a_mimic_joint(panda, panda_fingers, tmp_path):
    from hybrid_collision.codegen.model_codegen import generate_c

    _, model = panda_fingers
    lib = generate_c(model, tmp_path / "fingers")
    qs = np.random.default_rng(3).uniform(panda.lower_limits, panda.upper_limits, (30, 8))
    want = model.evaluate(qs)
    got = lib.evaluate(qs)
    np.testing.assert_allclose(got.distances, want.distances, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.jacobians, want.jacobians, rtol=0, atol=1e-12)
    one = lib.evaluate(np.r_[qs[0], 0.5])  # a full-length q: the follower's own value is not read
    np.testing.assert_allclose(one.distances, want.distances[0], atol=1e-12)
    np.testing.assert_allclose(lib.evaluate(qs[0]).jacobians, want.jacobians[0], atol=1e-12)


DP_TOML = """
format_version = 1
name = "dp"
[robot]
example_robot_data = "double_pendulum_continuous"
[controller.capsule]
d0 = 0.05
ke = 60.0
kv = 0.0
[controller.joint_space]
d0 = 0.2
ke = 20.0
kv = 0.0
[[capsule_pairs]]
a = "base_link"
b = "link1"
[[joint_space_pairs]]
bodies_a = ["base_link"]
bodies_b = ["link2"]
joints = ["joint1", "joint2"]
n_random = 400
n_surface = 80
grid = 20
[joint_space_pairs.approximator]
method = "mlp"
hidden = [4]
max_iter = 100
refine_rounds = 0
tune_iter = 50
calibration = { search = false }
"""


def test_continuous_joints_are_periodic_in_every_row(tmp_path):
    """double_pendulum_continuous (two continuous joints): a capsule row and a learned row give the
    same distance and Jacobian at θ and θ + 2πk, in Python, CasADi and the compiled C; a full
    Pinocchio q ((cos, sin) per joint) gives the same too."""
    import tomllib

    from hybrid_collision.codegen.model_codegen import generate_c

    model = hc.build_model(parse_config(tomllib.loads(DP_TOML)), progress=False)
    robot = model.robot
    assert robot.continuous_joints == ("joint1", "joint2") and robot.nq == 2 and robot.full_nq == 4
    assert model.learned_pairs[0].approximator.features_.periodic == (True, True)
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (20, 2))
    turned = q + 2 * np.pi * np.array([1.0, -3.0])
    full = np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q[:, 1]), np.sin(q[:, 1])])
    lib = generate_c(model, tmp_path / "dp")
    for evaluator in (model, model.set_backend("casadi"), lib):
        base = evaluator.evaluate(q)
        for other in (evaluator.evaluate(turned), evaluator.evaluate(full)):
            np.testing.assert_allclose(other.distances, base.distances, rtol=0, atol=1e-10)
            np.testing.assert_allclose(other.jacobians, base.jacobians, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lib.evaluate(q).distances, model.set_backend("numpy").evaluate(q).distances,
                               rtol=0, atol=1e-12)


def test_joint_space_pair_over_a_continuous_joint_spans_one_turn():
    robot = hc.load_robot("double_pendulum_continuous")
    pair = JointSpacePair(robot, ["base_link"], ["link2"], ["joint1", "joint2"])
    assert pair.periodic.tolist() == [True, True]
    np.testing.assert_allclose(pair.span, [2 * np.pi, 2 * np.pi])
    np.testing.assert_allclose(pair.wrap(np.array([[4.0, -7.0]])), [[4.0 - 2 * np.pi, -7.0 + 2 * np.pi]])
    with pytest.raises(hc.InputError, match=r"'joint1' is a continuous joint.*one full turn"):
        JointSpacePair(robot, ["base_link"], ["link2"], ["joint1", "joint2"], box=[[-1, 1], [-np.pi, np.pi]])


def test_continuous_joints_of_a_loader_model():
    """kinova (three continuous arm joints, a reference posture): the robot's frames at angles θ equal
    the loader's own model at (cos θ, sin θ); the SRDF posture is converted."""

    robot = hc.load_robot("kinova")
    loaded = erd.load("kinova").model
    assert len(robot.continuous_joints) == 3 and robot.nq == 6 and loaded.nq == 9
    q = np.random.default_rng(5).uniform(-6, 6, robot.nq)
    full = np.zeros(loaded.nq)
    for j, name in enumerate(robot.joint_names):
        joint = loaded.joints[loaded.getJointId(name)]
        full[joint.idx_q:joint.idx_q + joint.nq] = (np.cos(q[j]), np.sin(q[j])) if joint.nq == 2 else q[j]
    continuous = np.isin(robot.joint_names, robot.continuous_joints)
    np.testing.assert_allclose(robot.actuated_q(full), np.where(continuous, np.arctan2(np.sin(q), np.cos(q)), q),
                               atol=1e-14)
    data, ref = robot.model.createData(), loaded.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    pin.framesForwardKinematics(loaded, ref, full)
    for fid in range(robot.model.nframes):
        np.testing.assert_allclose(data.oMf[fid].homogeneous, ref.oMf[fid].homogeneous, atol=1e-12)
    for entry in loaded.referenceConfigurations:
        np.testing.assert_allclose(robot.model.referenceConfigurations[entry.key()],
                                   robot.actuated_q(np.asarray(entry.data())), atol=1e-14)


def test_mobile_manipulator_loads():
    """tiago: 48 joints, continuous wheels."""
    robot = hc.load_robot("tiago")
    assert set(robot.continuous_joints) == {"wheel_left_joint", "wheel_right_joint"}
    assert robot.nq == 48 and robot.full_nq == 50
    assert all(robot.joint_limits(j) == (-np.pi, np.pi) for j in robot.continuous_joints)


def test_follower_before_its_leader_stays_independent(tmp_path):
    """Pinocchio's mimic joint needs its leader earlier in the joint order: otherwise the follower
    stays a joint of q, with a warning naming it."""
    urdf = tmp_path / "early.urdf"
    urdf.write_text(textwrap.dedent("""\
        <robot name="early">
          <link name="base"/><link name="l1"/><link name="l2"/>
          <joint name="a_follower" type="revolute"><parent link="base"/><child link="l1"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
            <mimic joint="b_leader"/></joint>
          <joint name="b_leader" type="revolute"><parent link="base"/><child link="l2"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        </robot>"""))
    with pytest.warns(UserWarning, match="a_follower stay independent"):
        robot = hc.load_robot(urdf=urdf)
    assert robot.joint_names == ["a_follower", "b_leader"] and robot.mimic_joints == ()


def test_unsupported_joint_kind_is_named(tmp_path):
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(textwrap.dedent("""\
        <robot name="slider">
          <link name="base"/><link name="arm"/><link name="plate"/>
          <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
          <joint name="table" type="planar"><parent link="arm"/><child link="plate"/><axis xyz="0 0 1"/></joint>
        </robot>"""))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(hc.RobotError, match=r"joint 'table' .*JointModelPlanar.*Lock it"):
            hc.load_robot(urdf=urdf)
