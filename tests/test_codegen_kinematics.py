"""Symbolic kinematics (CasADi SX) against Pinocchio's forward kinematics and frame Jacobians."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.codegen.kinematics import SymbolicKinematics, joint_axis


def _random_q(model, rng, n):
    return rng.uniform(-np.pi, np.pi, (n, model.nq))


def _check_against_pinocchio(model, frames, n_configs, seed, atol=1e-12):
    kin = SymbolicKinematics(model)
    f = kin.frames_function(frames)
    data = model.createData()
    rng = np.random.default_rng(seed)
    for q in _random_q(model, rng, n_configs):
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        out = f(q)
        for k, fid in enumerate(frames):
            rot, pos, jac = (np.array(out[3 * k + i]) for i in range(3))
            np.testing.assert_allclose(rot, data.oMf[fid].rotation, rtol=0, atol=atol)
            np.testing.assert_allclose(pos.ravel(), data.oMf[fid].translation, rtol=0, atol=atol)
            ref = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(jac, ref, rtol=0, atol=atol)


@pytest.mark.parametrize("robot", ["solo12", "panda", "ur5"])
def test_all_frames_match_pinocchio(robot):
    model = hc.load_robot(robot).model
    _check_against_pinocchio(model, list(range(model.nframes)), n_configs=25, seed=1)


def test_talos_frames_match_pinocchio():
    model = hc.load_robot("talos").model
    assert model.nq == 32
    # every joint frame (all branches of the tree) plus the body frames of the arms
    frames = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.JOINT or "arm" in f.name]
    _check_against_pinocchio(model, frames, n_configs=8, seed=2)


def test_panda_has_prismatic_unaligned_joint():
    """panda_finger_joint2 is a PrismaticUnaligned joint (axis −y) in the URDF; the robot makes it a
    mimic of panda_finger_joint1, whose motion the kinematics read back."""
    import example_robot_data as erd

    raw = erd.load("panda").model
    assert raw.joints[raw.getJointId("panda_finger_joint2")].shortname() == "JointModelPrismaticUnaligned"
    model = hc.load_robot("panda").model
    axis = joint_axis(model, model.getJointId("panda_finger_joint2"))
    assert axis.kind == "prismatic" and axis.mimic and axis.index == 7 and (axis.scale, axis.offset) == (1.0, 0.0)
    np.testing.assert_allclose(axis.axis, [0, -1, 0])


def _synthetic_model(seed):
    """A branching tree with every supported joint type, unaligned axes and random placements."""
    rng = np.random.default_rng(seed)

    def unit():
        a = rng.normal(size=3)
        return a / np.linalg.norm(a)

    model = pin.Model()
    makers = [
        lambda: pin.JointModelRX(), lambda: pin.JointModelRY(), lambda: pin.JointModelRZ(),
        lambda: pin.JointModelRevoluteUnaligned(unit()), lambda: pin.JointModelPX(),
        lambda: pin.JointModelPY(), lambda: pin.JointModelPZ(),
        lambda: pin.JointModelPrismaticUnaligned(unit()), lambda: pin.JointModelRevoluteUnaligned(unit()),
    ]
    parents = [0, 1, 2, 1, 4, 0, 6, 7, 3]
    for k, (make, parent) in enumerate(zip(makers, parents)):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        jid = model.addJoint(parent, make(), placement, f"j{k}")
        frame = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        model.addFrame(pin.Frame(f"frame{k}", jid, frame, pin.FrameType.OP_FRAME))
    return model


def test_unaligned_revolute_and_prismatic_joints():
    model = _synthetic_model(seed=3)
    kinds = {model.joints[j].shortname() for j in range(1, model.njoints)}
    assert {"JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned", "JointModelPX"} <= kinds
    _check_against_pinocchio(model, list(range(model.nframes)), n_configs=30, seed=4)


def test_jacobian_columns_off_the_path_are_structural_zeros(solo12):
    kin = SymbolicKinematics(solo12.model)
    for leg, cols in [("FL", {0, 1, 2}), ("HR", {9, 10, 11})]:
        jac = kin.frame_jacobian_world_aligned(f"{leg}_FOOT")
        assert set(jac.sparsity().get_col()) == cols
    # a frame on the base has an empty Jacobian
    assert kin.frame_jacobian_world_aligned("base_link").nnz() == 0


def test_point_jacobian_matches_finite_differences(solo12):
    """Velocity Jacobian of a point fixed to the lower leg at an offset from its frame."""
    kin = SymbolicKinematics(solo12.model)
    rot, pos = kin.frame_placement("FR_LOWER_LEG")
    offset = np.array([0.01, -0.02, -0.12])
    point = pos + ca.mtimes(rot, offset)
    joint = solo12.model.frames[solo12.model.getFrameId("FR_LOWER_LEG")].parentJoint
    f = ca.Function("p", [kin.q], [point, kin.point_jacobian(joint, point)])
    q = np.random.default_rng(5).uniform(-2, 2, 12)
    jac = np.array(f(q)[1])
    h = 1e-6
    fd = np.column_stack([
        (np.array(f(q + h * e)[0]) - np.array(f(q - h * e)[0])).ravel() / (2 * h) for e in np.eye(12)
    ])
    np.testing.assert_allclose(jac, fd, atol=1e-8)


def test_shared_prefix_is_built_once(solo12):
    """Two frames of one leg in one function cost fewer operations than the two separately."""
    model = solo12.model

    def n_instructions(frames):
        return SymbolicKinematics(model).frames_function(frames).n_instructions()

    both = n_instructions(["FL_FOOT", "FL_LOWER_LEG"])
    assert both < n_instructions(["FL_FOOT"]) + n_instructions(["FL_LOWER_LEG"])
    kin = SymbolicKinematics(model)
    assert kin.frame_placement("FL_FOOT")[1] is kin.frame_placement("FL_FOOT")[1]


def test_kinematics_on_an_expression(solo12):
    """q may be any SX expression, e.g. a sign-flipped configuration."""
    s = ca.SX.sym("s", 12)
    flip = np.array([-1, 1, 1] * 4, dtype=float)
    kin = SymbolicKinematics(solo12.model, q=s * flip)
    f = ca.Function("f", [s], [kin.frame_placement("FR_FOOT")[1]])
    q = np.random.default_rng(6).uniform(-1, 1, 12)
    data = solo12.model.createData()
    pin.framesForwardKinematics(solo12.model, data, q * flip)
    np.testing.assert_allclose(np.array(f(q)).ravel(), data.oMf[solo12.model.getFrameId("FR_FOOT")].translation,
                               atol=1e-12)


@pytest.mark.parametrize("joint, name", [
    (lambda: pin.JointModelSpherical(), "JointModelSpherical"),
    (lambda: pin.JointModelRUBX(), "JointModelRUBX"),
    (lambda: pin.JointModelPlanar(), "JointModelPlanar"),
])
def test_unsupported_joint_is_named(joint, name):
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "fine_joint")
    model.addJoint(jid, joint(), pin.SE3.Identity(), "odd_joint")
    with pytest.raises(hc.RobotError, match=rf"'odd_joint'.*{name}"):
        SymbolicKinematics(model)


def test_bad_frame_and_q_shape(solo12):
    kin = SymbolicKinematics(solo12.model)
    with pytest.raises(hc.RobotError, match="no frame 'FL_FOOTT'"):
        kin.frame_placement("FL_FOOTT")
    with pytest.raises(hc.RobotError, match="shape"):
        SymbolicKinematics(solo12.model, q=ca.SX.sym("q", 11))
