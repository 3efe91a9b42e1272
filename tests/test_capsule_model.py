"""The capsule part of the model against Pinocchio kinematics and coal's exact mesh distances."""

import coal
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.capsules.bodies import body_capsules
from hybrid_collision.capsules.fit import coverage_margin
from hybrid_collision.capsules.model import CapsuleModel, CapsulePair


@pytest.fixture(scope="module")
def capsule_model(solo12, solo12_paper_config):
    pairs = [CapsulePair(p.body_a, p.body_b) for p in solo12_paper_config.capsule_pairs]
    return CapsuleModel(solo12, pairs, body_capsules(solo12, solo12_paper_config))


def _random_q(n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 12))


def _central_difference(model, q, eps=1e-6):
    fd = np.zeros((len(model.pairs), q.size))
    for j in range(q.size):
        dq = np.zeros(q.size)
        dq[j] = eps
        fd[:, j] = (model.evaluate(q + dq, jacobians=False).distances
                    - model.evaluate(q - dq, jacobians=False).distances) / (2 * eps)
    return fd


def test_solo12_has_the_20_paper_pairs(capsule_model):
    assert len(capsule_model.pair_names) == 20
    assert capsule_model.pair_names[0] == "FL_UPPER_LEG:FR_UPPER_LEG"


def test_fitted_capsules_cover_every_vertex(solo12, capsule_model):
    for body, capsule in capsule_model.capsules.items():
        assert coverage_margin(capsule, solo12.body_vertices(body)) <= 1e-12, body


@pytest.mark.parametrize("sign", [1, -1], ids=["separated", "penetrating"])
def test_jacobian_matches_finite_differences(capsule_model, sign):
    """J·v = ḋ with the same sign on both sides of contact (d < 0 included)."""
    q = _random_q(3000, seed=1)
    out = capsule_model.evaluate(q)
    # pairs with a clear margin from 0 (and segments not intersecting), on the requested side
    candidates = np.argwhere((sign * out.distances > 2e-3))
    rng = np.random.default_rng(2)
    checked = 0
    for i, k in candidates[rng.permutation(len(candidates))[:40]]:
        fd = _central_difference(capsule_model, q[i])
        jac = out.jacobians[i]
        scale = max(1.0, np.abs(fd[k]).max())
        np.testing.assert_allclose(jac[k], fd[k], rtol=1e-6, atol=1e-6 * scale)
        checked += 1
    assert checked >= 20


def test_jacobian_is_velocity_of_distance(capsule_model):
    """ḋ along a joint-space motion equals J v (integrating the motion with Pinocchio)."""
    rng = np.random.default_rng(3)
    q = _random_q(1, seed=4)[0]
    v = rng.normal(size=12)
    h = 1e-7
    q_next = pin.integrate(capsule_model.robot.model, q, v * h)
    q_prev = pin.integrate(capsule_model.robot.model, q, -v * h)
    rate = (capsule_model.evaluate(q_next).distances - capsule_model.evaluate(q_prev).distances) / (2 * h)
    np.testing.assert_allclose(capsule_model.evaluate(q).jacobians @ v, rate, atol=1e-6)


def test_batch_equals_single(capsule_model):
    q = _random_q(7, seed=5).reshape(7, 12)
    batch = capsule_model.evaluate(q.reshape(7, 1, 12))
    assert batch.distances.shape == (7, 1, 20) and batch.jacobians.shape == (7, 1, 20, 12)
    for i in range(7):
        single = capsule_model.evaluate(q[i])
        np.testing.assert_array_equal(single.distances, batch.distances[i, 0])
        np.testing.assert_array_equal(single.jacobians, batch.jacobians[i, 0])


def test_accepts_floating_base_q(capsule_model):
    q = _random_q(1, seed=6)[0]
    full = np.concatenate([[0.1, 0.2, 0.3, 0, 0, 0, 1], q])
    np.testing.assert_array_equal(capsule_model.evaluate(full).distances, capsule_model.evaluate(q).distances)


def test_capsules_are_conservative_against_meshes(solo12, capsule_model):
    """Capsule distance ≤ exact coal mesh distance of the same bodies; mesh collision ⇒ d < 0."""
    geom, model = solo12.collision_model, solo12.model
    data, geom_data = model.createData(), pin.GeometryData(geom)
    rng = np.random.default_rng(7)
    q_all = rng.uniform(-np.pi, np.pi, (60, 12))
    out = capsule_model.evaluate(q_all, jacobians=False)
    collisions = 0
    for i, q in enumerate(q_all):
        pin.updateGeometryPlacements(model, data, geom, geom_data, q)
        for k, pair in enumerate(capsule_model.pairs):
            mesh_d, hit = np.inf, False
            for ga in solo12.body_geometry_ids(pair.body_a):
                for gb in solo12.body_geometry_ids(pair.body_b):
                    oa, ob = geom.geometryObjects[ga], geom.geometryObjects[gb]
                    ta = coal.Transform3s(geom_data.oMg[ga].rotation, geom_data.oMg[ga].translation)
                    tb = coal.Transform3s(geom_data.oMg[gb].rotation, geom_data.oMg[gb].translation)
                    creq, cres = coal.CollisionRequest(), coal.CollisionResult()
                    if coal.collide(oa.geometry, ta, ob.geometry, tb, creq, cres):
                        hit = True
                        continue
                    dreq, dres = coal.DistanceRequest(), coal.DistanceResult()
                    mesh_d = min(mesh_d, coal.distance(oa.geometry, ta, ob.geometry, tb, dreq, dres))
            if hit:
                collisions += 1
                assert out.distances[i, k] < 0, (i, pair.name)
            else:
                assert out.distances[i, k] <= mesh_d + 1e-9, (i, pair.name, out.distances[i, k], mesh_d)
    assert collisions > 0  # the sample does reach mesh collisions


def test_bad_q(capsule_model):
    with pytest.raises(hc.InputError, match="shape"):
        capsule_model.evaluate(np.zeros(5))
    with pytest.raises(hc.InputError, match="non-finite"):
        capsule_model.evaluate(np.full(12, np.inf))
