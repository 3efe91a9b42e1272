"""Safety controller (eq. 9–10) on the capsule pairs of Solo12."""

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.build import build_capsule_model
from hybrid_collision.controller import SafetyController


@pytest.fixture(scope="module")
def model(solo12, solo12_paper_config):
    return build_capsule_model(solo12_paper_config, solo12)


def _configurations_with_active_pairs(model, n=400, seed=0):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, model.nq))
    d = model.evaluate(q, jacobians=False).distances
    return q[(d < 0.05).any(axis=1)]


def test_torque_is_sum_of_pair_terms(model):
    ctrl = SafetyController(model, kv=0.5, torque_limit=1e9)
    q = _configurations_with_active_pairs(model)[:5]
    v = np.random.default_rng(1).normal(size=q.shape)
    out = ctrl.compute(q, v)
    res = model.evaluate(q)
    for i in range(len(q)):
        tau = np.zeros(model.nq)
        for k in range(len(model.pair_names)):
            d, jac = res.distances[i, k], res.jacobians[i, k]
            if d < 0.05:
                tau += jac * (-60.0 * (d - 0.05) - 0.5 * jac @ v[i])
        np.testing.assert_allclose(out.unsaturated_torque[i], tau, atol=1e-12)
        assert out.active[i].sum() == (res.distances[i] < 0.05).sum() > 0


def test_inactive_far_from_collision(model):
    q = np.zeros(model.nq)  # legs straight down, far apart
    out = SafetyController(model).compute(q, np.ones(model.nq))
    assert not out.active.any() and np.all(out.torque == 0)


def test_saturation_keeps_direction(model):
    ctrl = SafetyController(model, ke=1e4, torque_limit=2.7)
    q = _configurations_with_active_pairs(model)[:20]
    out = ctrl.compute(q, np.zeros_like(q))
    assert np.all(np.abs(out.torque) <= 2.7 + 1e-12)
    big = np.abs(out.unsaturated_torque).max(axis=1) > 2.7
    assert big.any()
    for raw, sat in zip(out.unsaturated_torque[big], out.torque[big]):
        cos = raw @ sat / np.linalg.norm(raw) / np.linalg.norm(sat)
        assert cos == pytest.approx(1.0, abs=1e-12)


def test_repulsive_torque_increases_distance(model):
    """A small step along τ (as a velocity) increases the active pair distances' weighted sum."""
    ctrl = SafetyController(model, torque_limit=1e9)
    for q in _configurations_with_active_pairs(model)[:10]:
        out = ctrl.compute(q, np.zeros(model.nq))
        step = 1e-6 * out.torque
        before = model.evaluate(q, jacobians=False).distances
        after = model.evaluate(q + step, jacobians=False).distances
        assert np.sum(out.forces * (after - before)) > 0


def test_bad_gains_and_inputs(model):
    with pytest.raises(hc.InputError, match="one value per pair"):
        SafetyController(model, d0=np.ones(3))
    with pytest.raises(hc.InputError, match=r"ke must be within \[0, 1e\+09\], got -1.0: .*attracts"):
        SafetyController(model, ke=-1.0)
    with pytest.raises(hc.InputError, match=r"d0 must be within \[0, 1000\], got 1e\+308"):
        SafetyController(model, ke=1e308, d0=1e308)
    with pytest.raises(hc.InputError, match=r"kv must be within"):
        SafetyController(model, kv=1e12)
    with pytest.raises(hc.InputError, match="torque_limit"):
        SafetyController(model, torque_limit=0.0)
    ctrl = SafetyController(model)
    # the largest accepted gains and an absurd velocity still give a finite torque
    tau = SafetyController(model, ke=1e9, kv=1e9, d0=1e3).torque(np.zeros(12), np.full(12, 1e300))
    assert np.all(np.isfinite(tau)) and np.abs(tau).max() <= 2.7 + 1e-12
    with pytest.raises(hc.InputError, match="v must have shape"):
        ctrl.torque(np.zeros(12), np.zeros(11))
    with pytest.raises(hc.InputError, match="non-finite"):
        ctrl.torque(np.zeros(12), np.full(12, np.nan))
