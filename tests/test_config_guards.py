"""Config guards: each bad config (a small TOML file) is refused by name, or its automatic fix is
recorded, before any sampling."""

import math
import textwrap

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.build import build_model
from hybrid_collision.config import validate_against_robot
from hybrid_collision.errors import ConfigError


@pytest.fixture(scope="module")
def panda():
    return hc.load_robot("panda")


def write_config(tmp_path, body: str, robot: str = "solo12"):
    """A config file: header for ``robot``, then ``body`` (pairs in TOML)."""
    path = tmp_path / "robot.toml"
    path.write_text(f'format_version = 1\nname = "guards"\n[robot]\nexample_robot_data = "{robot}"\n'
                    + textwrap.dedent(body))
    return path


def load(tmp_path, body: str, robot: str = "solo12"):
    return hc.load_config(write_config(tmp_path, body, robot))


def checked(tmp_path, body: str, robot_model, robot: str = "solo12"):
    """Parse and check against the robot; the per-pair defaults."""
    return validate_against_robot(load(tmp_path, body, robot), robot_model)


def capsule(a: str, b: str, extra: str = "") -> str:
    return f'\n[[capsule_pairs]]\na = "{a}"\nb = "{b}"\n{extra}\n'


def joint_pair(bodies_a, bodies_b, joints, extra: str = "") -> str:
    q = lambda names: "[" + ", ".join(f'"{n}"' for n in names) + "]"  # noqa: E731
    return f"\n[[joint_space_pairs]]\nbodies_a = {q(bodies_a)}\nbodies_b = {q(bodies_b)}\njoints = {q(joints)}\n{extra}\n"


SHOULDER = (["base_link"], ["FL_UPPER_LEG"], ["FL_HAA", "FL_HFE"])
SHOULDER_3D = (["base_link"], ["FL_UPPER_LEG", "FL_LOWER_LEG"])


# ------------------------------------------------------------------ 1. joints moving the pair


def test_a_joint_moving_the_bodies_missing_from_joints_is_an_error(tmp_path, solo12):
    body = joint_pair(*SHOULDER_3D, ["FL_HAA", "FL_HFE"])
    with pytest.raises(ConfigError, match=r"'base_link:FL_UPPER_LEG\+FL_LOWER_LEG'.*also depends on 'FL_KFE'.*"
                                          r"add 'FL_KFE' to joints.*fixed_joints = \[\.\.\.\]"):
        checked(tmp_path, body, solo12)


def test_fixed_joints_is_the_explicit_way_to_hold_such_a_joint(tmp_path, solo12):
    body = joint_pair(*SHOULDER_3D, ["FL_HAA", "FL_HFE"], 'fixed_joints = ["FL_KFE"]\nq_rest = { FL_KFE = -1.0 }')
    assert checked(tmp_path, body, solo12) == {"base_link:FL_UPPER_LEG+FL_LOWER_LEG": []}
    assert load(tmp_path, body).joint_space_pairs[0].fixed_joints == ("FL_KFE",)


def test_more_missing_joints_than_room_suggests_splitting(tmp_path, panda):
    body = joint_pair(["panda_link0"], ["panda_link3", "panda_link5"], ["panda_joint1", "panda_joint2"])
    with pytest.raises(ConfigError, match=r"depends on 'panda_joint3', 'panda_joint4', 'panda_joint5'.*"
                                          r"5 joints move these bodies, a pair learns at most 3: split the pair"):
        checked(tmp_path, body, panda, "panda")


@pytest.mark.parametrize(
    "joints, extra, words",
    [
        (["FL_HAA", "FL_HFE", "FR_KFE"], "", r"joints lists 'FR_KFE', which does not move bodies_a"),
        (["FL_HAA", "FL_HFE"], 'fixed_joints = ["HL_KFE"]', r"fixed_joints lists 'HL_KFE'.*remove it from fixed_joints"),
    ],
    ids=["joints", "fixed_joints"],
)
def test_a_joint_not_moving_the_bodies_is_an_error(tmp_path, solo12, joints, extra, words):
    with pytest.raises(ConfigError, match=words):
        checked(tmp_path, joint_pair(*SHOULDER[:2], joints, extra), solo12)


def test_a_joint_both_learned_and_fixed_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match=r"'FL_HFE' in both joints and fixed_joints"):
        load(tmp_path, joint_pair(*SHOULDER, 'fixed_joints = ["FL_HFE"]'))


# ------------------------------------------------------------------ 2. one pair, listed once


@pytest.mark.parametrize(
    "body, words",
    [
        (capsule("FL_UPPER_LEG", "FR_UPPER_LEG") + capsule("FR_UPPER_LEG", "FL_UPPER_LEG"),
         r"capsule pair 'FL_UPPER_LEG:FR_UPPER_LEG' \(\[\[capsule_pairs\]\] #1\) and capsule pair "
         r"'FR_UPPER_LEG:FL_UPPER_LEG' \(\[\[capsule_pairs\]\] #2\).*in both orders"),
        (capsule("FL_UPPER_LEG", "FR_UPPER_LEG") + capsule("FL_UPPER_LEG", "FR_UPPER_LEG"),
         r"#1\) and capsule pair 'FL_UPPER_LEG:FR_UPPER_LEG' \(\[\[capsule_pairs\]\] #2\).*listed twice"),
        (capsule("FL_UPPER_LEG", "base_link") + joint_pair(*SHOULDER),
         r"capsule pair 'FL_UPPER_LEG:base_link'.*joint-space pair 'base_link:FL_UPPER_LEG'.*in both orders"),
        (joint_pair(*SHOULDER) + joint_pair(["FL_UPPER_LEG"], ["base_link"], ["FL_HAA", "FL_HFE"]),
         r"'base_link:FL_UPPER_LEG'.*'FL_UPPER_LEG:base_link'.*in both orders"),
    ],
    ids=["capsule-reversed", "capsule-twice", "capsule-and-joint-space", "joint-space-reversed"],
)
def test_a_pair_listed_twice_is_an_error(tmp_path, body, words):
    with pytest.raises(ConfigError, match=words):
        load(tmp_path, body)


def test_a_name_listed_twice_in_a_group_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match=r"bodies_b lists 'FL_UPPER_LEG' twice"):
        load(tmp_path, joint_pair(["base_link"], ["FL_UPPER_LEG", "FL_UPPER_LEG"], ["FL_HAA", "FL_HFE"]))


# ------------------------------------------------------------------ 3. bodies on one joint


def test_a_capsule_pair_on_one_joint_is_an_error(tmp_path, solo12):
    with pytest.raises(ConfigError, match=r"'FL_LOWER_LEG:FL_FOOT': both bodies are rigidly attached to joint "
                                          r"'FL_KFE'.*zero Jacobian.*remove the pair"):
        checked(tmp_path, capsule("FL_LOWER_LEG", "FL_FOOT"), solo12)


# ------------------------------------------------------------------ 4. SRDF Adjacent pairs


def test_a_capsule_pair_the_srdf_marks_adjacent_is_an_error(tmp_path, panda):
    with pytest.raises(ConfigError, match=r"'panda_link1:panda_link2': the robot's SRDF marks links 'panda_link1' "
                                          r"and 'panda_link2' as Adjacent.*remove the pair"):
        checked(tmp_path, capsule("panda_link1", "panda_link2"), panda, "panda")


def test_adjacent_goes_by_joint_a_body_is_every_mesh_on_its_joint(tmp_path, panda):
    """panda_hand is on panda_link7's joint, which the SRDF marks Adjacent to panda_link6."""
    with pytest.raises(ConfigError, match=r"links 'panda_link6' and 'panda_link7' as Adjacent.*\('panda_link6' and "
                                          r"'panda_hand' are on their joints"):
        checked(tmp_path, capsule("panda_link6", "panda_hand"), panda, "panda")


def test_a_group_holding_an_adjacent_body_is_an_error(tmp_path, panda):
    body = joint_pair(["panda_link0"], ["panda_link1", "panda_link2"], ["panda_joint1", "panda_joint2"])
    with pytest.raises(ConfigError, match=r"'panda_link0' and 'panda_link1' as Adjacent.*remove 'panda_link0' or "
                                          r"'panda_link1' from its group"):
        checked(tmp_path, body, panda, "panda")


def test_never_and_default_srdf_entries_are_not_trusted(tmp_path, panda):
    # panda_link3:panda_link5 is "Never", panda_link5:panda_link7 "Default" in the SRDF
    body = capsule("panda_link3", "panda_link5") + capsule("panda_link5", "panda_link7")
    assert checked(tmp_path, body, panda, "panda") == {}
    assert ("panda_link1", "panda_link2") in panda.adjacent_links
    assert ("panda_link3", "panda_link5") not in panda.adjacent_links


# ------------------------------------------------------------------ 5. gains


@pytest.mark.parametrize(
    "body, words",
    [
        (capsule("FL_UPPER_LEG", "FR_UPPER_LEG", "d0 = -0.01"),
         r"\[\[capsule_pairs\]\] #1 \(FL_UPPER_LEG:FR_UPPER_LEG\)\.d0 must be ≥ 0, got -0.01: .*switches the pair off"),
        (capsule("FL_UPPER_LEG", "FR_UPPER_LEG", "ke = -60"), r"FR_UPPER_LEG\)\.ke must be ≥ 0, got -60.0"),
        (joint_pair(*SHOULDER, "kv = -1"), r"\('base_link:FL_UPPER_LEG'\)\.kv must be ≥ 0, got -1.0"),
        ("[controller.capsule]\nd0 = -0.05\n" + capsule("FL_UPPER_LEG", "FR_UPPER_LEG"),
         r"\[controller.capsule\]\.d0 must be ≥ 0"),
        (capsule("FL_UPPER_LEG", "FR_UPPER_LEG", "ke = inf"), r"FR_UPPER_LEG\)\.ke must be finite, got inf"),
        (joint_pair(*SHOULDER, "d0 = nan"), r"\('base_link:FL_UPPER_LEG'\)\.d0 must be finite, got nan"),
    ],
    ids=["d0", "ke", "kv", "default-d0", "inf", "nan"],
)
def test_bad_gains_are_errors_naming_the_pair_and_key(tmp_path, body, words):
    with pytest.raises(ConfigError, match=words):
        load(tmp_path, body)


# ------------------------------------------------------------------ 6. box and q_rest vs the joint limits

# the right finger follows the left (URDF <mimic>): the pair of link6 and a finger moves by joint 7 and the finger
FINGERS = (["panda_link6"], ["panda_leftfinger"], ["panda_joint7", "panda_finger_joint1"])


def test_the_default_box_of_a_prismatic_joint_is_its_limits(tmp_path, panda):
    notes = checked(tmp_path, joint_pair(*FINGERS), panda, "panda")["panda_link6:panda_leftfinger"]
    assert "box of panda_finger_joint1: its limits [0, 0.04]" in notes
    pair = hc.learning.pair_from_config(panda, load(tmp_path, joint_pair(*FINGERS), "panda").joint_space_pairs[0])
    assert pair.box.tolist() == [[-2.8973, 2.8973], [0.0, 0.04]] and not pair.periodic.any()


def test_the_default_box_is_periodic_only_for_a_revolute_joint_reaching_every_angle(tmp_path, panda, solo12):
    pair = hc.learning.pair_from_config(panda, load(tmp_path, joint_pair(["panda_link3"], ["panda_link5"],
                                                                         ["panda_joint4", "panda_joint5"]),
                                                    "panda").joint_space_pairs[0])
    assert pair.box.tolist() == [[-3.0718, -0.0698], [-2.8973, 2.8973]] and not pair.periodic.any()
    solo = hc.learning.pair_from_config(solo12, load(tmp_path, joint_pair(*SHOULDER)).joint_space_pairs[0])
    assert solo.box.tolist() == [[-math.pi, math.pi]] * 2 and solo.periodic.all()  # limits ±10 rad


def test_a_box_outside_the_joint_limits_is_an_error(tmp_path, panda):
    body = joint_pair(*FINGERS, "box = [[-2.8, 2.8], [-3.14159, 3.14159]]")
    with pytest.raises(ConfigError, match=r"'panda_link6:panda_leftfinger': box row 1 \(panda_finger_joint1\) "
                                          r"\[-3.14159, 3.14159\] goes outside the joint's limits \[0, 0.04\]"):
        checked(tmp_path, body, panda, "panda")


def test_build_refuses_before_any_sampling(tmp_path):
    path = write_config(tmp_path, joint_pair(*FINGERS, "box = [[-2.8, 2.8], [0.0, 0.05]]"), "panda")
    with pytest.raises(ConfigError, match=r"goes outside the joint's limits"):
        build_model(hc.load_config(path))


def test_a_default_rest_value_outside_the_limits_is_the_nearest_limit_and_recorded(tmp_path, panda):
    body = joint_pair(["panda_link5"], ["panda_link7"], ["panda_joint6", "panda_joint7"])
    notes = checked(tmp_path, body, panda, "panda")["panda_link5:panda_link7"]
    assert notes == ["box of panda_joint6: its limits [-0.0175, 3.7525]", "box of panda_joint7: its limits [-2.8973, 2.8973]",
                     "q_rest of panda_joint4: -0.0698, its nearest limit (0 is outside its limits)"]
    pair = hc.learning.pair_from_config(panda, load(tmp_path, body, "panda").joint_space_pairs[0])
    assert pair.q_rest[panda.joint_index("panda_joint4")] == -0.0698


def test_a_given_rest_value_outside_the_limits_is_an_error(tmp_path, panda):
    body = joint_pair(["panda_link5"], ["panda_link7"], ["panda_joint6", "panda_joint7"], "q_rest = { panda_joint4 = 0.0 }")
    with pytest.raises(ConfigError, match=r"q_rest\['panda_joint4'\] = 0 is outside the joint's limits "
                                          r"\[-3.0718, -0.0698\]"):
        checked(tmp_path, body, panda, "panda")


def test_a_rest_value_for_a_learned_joint_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match=r"q_rest.FL_HFE: 'FL_HFE' is one of the pair's joints.*remove it from q_rest"):
        load(tmp_path, joint_pair(*SHOULDER, "q_rest = { FL_HFE = 0.5 }"))


def test_the_python_api_checks_the_rest_pose_too(panda):
    from hybrid_collision.jointspace.pair import JointSpacePair

    with pytest.raises(hc.InputError, match=r"q_rest\['panda_joint4'\] = 0 is outside the joint's limits"):
        JointSpacePair(panda, ["panda_link5"], ["panda_link7"], ["panda_joint6", "panda_joint7"], q_rest=np.zeros(9))
    pair = JointSpacePair(panda, ["panda_link5"], ["panda_link7"], ["panda_joint6", "panda_joint7"])
    assert pair.q_rest[panda.joint_index("panda_joint4")] == -0.0698


def test_a_robot_from_urdf_and_srdf_reads_the_same_adjacent_links(solo12):
    from pathlib import Path

    import example_robot_data as erd

    loader = erd.robots_loader.ROBOTS["solo12"]()
    share = Path(loader.model_path).resolve().parent.parent
    robot = hc.load_robot(urdf=loader.df_path, srdf=loader.srdf_path, package_dirs=[share])
    assert robot.adjacent_links == solo12.adjacent_links and ("FL_SHOULDER", "base_link") in robot.adjacent_links
    assert hc.load_robot(urdf=loader.df_path, package_dirs=[share]).adjacent_links == ()
