"""Stand dynamics (fixed base, ABA, semi-implicit Euler, torque limit), foot IK and references."""

import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.simulation import (
    MOTIONS, SOLO_ARMATURE, FootIK, Stand, StandState, leg_joints, make_reference,
)
from hybrid_collision.simulation.motions import SOLO12_NOMINAL

Q_NOMINAL = np.array(SOLO12_NOMINAL)


def test_step_is_semi_implicit_euler_on_the_equations_of_motion(solo12):
    stand = Stand(solo12.model, dt=1e-3)
    rng = np.random.default_rng(0)
    q, v, tau = Q_NOMINAL + rng.normal(0, 0.2, 12), rng.normal(0, 1, 12), rng.uniform(-1, 1, 12)
    new, applied = stand.step(StandState(q.copy(), v.copy()), tau)
    # M a + h(q, v) = τ, with M and h from CRBA / RNEA (independent of ABA)
    data = solo12.model.createData()
    mass = pin.crba(solo12.model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.rnea(solo12.model, data, q, v, np.zeros(12))
    a = np.linalg.solve(mass, tau - bias)
    np.testing.assert_allclose(new.v, v + 1e-3 * a, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(new.q, q + 1e-3 * new.v, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(applied, tau)


def test_gravity_pulls_the_hanging_legs_down(solo12):
    stand = Stand(solo12.model)
    state = StandState(np.zeros(12), np.zeros(12))
    state.q[1] = 0.5  # FL upper leg swung backwards: gravity brings it back towards hanging
    new, _ = stand.step(state, np.zeros(12))
    assert new.v[1] < 0


def test_torque_limit_clips_each_joint(solo12):
    stand = Stand(solo12.model, torque_limit=2.7)
    tau = np.linspace(-6, 6, 12)
    np.testing.assert_allclose(stand.saturate(tau), np.clip(tau, -2.7, 2.7))
    per_joint = Stand(solo12.model, torque_limit=np.arange(1, 13, dtype=float))
    assert np.all(np.abs(per_joint.saturate(np.full(12, 100.0))) == np.arange(1, 13))
    _, applied = stand.step(StandState(Q_NOMINAL.copy(), np.zeros(12)), np.full(12, 10.0))
    assert np.all(applied == 2.7)


def test_bad_parameters_raise(solo12):
    with pytest.raises(hc.InputError, match="torque_limit"):
        Stand(solo12.model, torque_limit=-1.0)
    with pytest.raises(hc.InputError, match="torque_limit"):
        Stand(solo12.model, torque_limit=np.ones(3))
    with pytest.raises(hc.InputError, match="dt"):
        Stand(solo12.model, dt=0.0)
    with pytest.raises(hc.InputError, match="armature"):
        Stand(solo12.model, armature=-1e-4)


def test_armature_is_applied_to_a_copy(solo12):
    stand = Stand(solo12.model, armature=SOLO_ARMATURE)
    assert np.all(stand.model.armature == SOLO_ARMATURE)
    assert np.all(solo12.model.armature == 0.0)


def test_passive_swing_keeps_its_energy_at_1ms(solo12):
    """Symplectic Euler at 1 ms on the URDF inertias (no armature) is stable: the total energy
    error stays within 2 % of the kinetic energy the legs reach while swinging freely."""
    stand = Stand(solo12.model, dt=1e-3)
    state = StandState(Q_NOMINAL + 0.3, np.zeros(12))
    e0 = stand.energy(state)
    drift, kinetic = [], []
    for _ in range(2000):
        state, _ = stand.step(state, np.zeros(12))
        drift.append(stand.energy(state) - e0)
        kinetic.append(pin.computeKineticEnergy(stand.model, stand.data, state.q, state.v))
    assert max(kinetic) > 0.1  # the legs really swing
    assert np.max(np.abs(drift)) < 0.02 * max(kinetic)


def test_tracking_converges_with_the_time_step(solo12):
    """PD tracking of the crossing-feet reference: dt 1 ms and 0.25 ms agree to < 2 mrad."""
    runs = []
    for dt in (1e-3, 2.5e-4):
        ref = make_reference(solo12.model, "crossing-feet", dt=dt, duration=0.5)
        stand = Stand(solo12.model, dt=dt)
        state = StandState(ref.q[0].copy(), ref.v[0].copy())
        qs = []
        for i in range(len(ref.t)):
            qs.append(state.q)
            state, _ = stand.step(state, 5.0 * (ref.q[i] - state.q) + 0.1 * (ref.v[i] - state.v))
        runs.append(np.array(qs))
    coarse, fine = runs[0], runs[1][::4][: len(runs[0])]
    assert np.max(np.abs(coarse - fine)) < 2e-3


def test_leg_joints(solo12):
    assert list(leg_joints(solo12.model, "FL_FOOT")) == [0, 1, 2]
    assert list(leg_joints(solo12.model, "HR_FOOT")) == [9, 10, 11]
    with pytest.raises(hc.RobotError, match="FL_TOE"):
        leg_joints(solo12.model, "FL_TOE")


def test_ik_reaches_targets_and_moves_only_the_legs(solo12):
    ik = FootIK(solo12.model, ["FL_FOOT", "HR_FOOT"])
    data = solo12.model.createData()
    q_goal = Q_NOMINAL.copy()
    q_goal[[0, 1, 2, 9, 10, 11]] += [0.2, -0.3, 0.4, -0.1, 0.2, -0.3]
    pin.framesForwardKinematics(solo12.model, data, q_goal)
    targets = np.array([data.oMf[solo12.model.getFrameId(f)].translation for f in ("FL_FOOT", "HR_FOOT")])
    q, residual, _ = ik.solve(targets, Q_NOMINAL)
    assert residual.max() < 1e-6
    pin.framesForwardKinematics(solo12.model, data, q)
    for f, target in zip(("FL_FOOT", "HR_FOOT"), targets):
        np.testing.assert_allclose(data.oMf[solo12.model.getFrameId(f)].translation, target, atol=1e-6)
    np.testing.assert_array_equal(q[3:9], Q_NOMINAL[3:9])


@pytest.mark.parametrize("name", sorted(MOTIONS))
def test_references_are_reachable_and_consistent(solo12, name):
    """IK residual ~0; v_ref (finite differences) maps to the analytic foot velocity of the ellipse."""
    motion = MOTIONS[name]
    ref = make_reference(solo12.model, name, duration=0.3)
    assert ref.max_ik_residual < 1e-6
    assert ref.q.shape == (301, 12) and ref.v.shape == (301, 12)
    np.testing.assert_allclose(ref.foot_positions, ref.foot_targets, atol=1e-6)
    data = solo12.model.createData()
    omega = 2 * np.pi / motion.period
    for i in (50, 150, 250):
        pin.computeJointJacobians(solo12.model, data, ref.q[i])
        pin.updateFramePlacements(solo12.model, data)
        for f, foot in enumerate(motion.feet):
            jac = pin.getFrameJacobian(solo12.model, data, solo12.model.getFrameId(foot.frame), pin.LOCAL_WORLD_ALIGNED)
            theta = foot.direction * omega * ref.t[i] + foot.phase
            analytic = foot.direction * omega * np.array([-foot.a * np.sin(theta), foot.b * np.cos(theta), 0.0])
            np.testing.assert_allclose(jac[:3] @ ref.v[i], analytic, atol=2e-4)
    moving = np.concatenate([leg_joints(solo12.model, f.frame) for f in motion.feet])
    still = np.setdiff1d(np.arange(12), moving)
    np.testing.assert_array_equal(ref.q[:, still], np.broadcast_to(Q_NOMINAL[still], (301, len(still))))


def test_unknown_motion(solo12):
    with pytest.raises(hc.InputError, match="crossing-feet"):
        make_reference(solo12.model, "moonwalk")
