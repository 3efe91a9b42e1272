"""Mesh ground truth: collisions and bracketed minimum distances vs brute-force coal on every pair."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from hybrid_collision.simulation import MeshGroundTruth, make_reference


def _transform(placement):
    return coal.Transform3s(placement.rotation, placement.translation)


@pytest.fixture(scope="module")
def brute(solo12):
    """20 configurations through the crossing-feet collision zone; coal on all 120 pairs, directly."""
    ref = make_reference(solo12.model, "crossing-feet", duration=1.0)
    qs = ref.q[450:750:15]
    gm = solo12.collision_model
    data, gdata = solo12.model.createData(), pin.GeometryData(gm)
    dist = np.empty((len(qs), len(gm.collisionPairs)))
    hit = np.zeros_like(dist, dtype=bool)
    for i, q in enumerate(qs):
        pin.updateGeometryPlacements(solo12.model, data, gm, gdata, q)
        for k, pair in enumerate(gm.collisionPairs):
            a, b = gm.geometryObjects[pair.first], gm.geometryObjects[pair.second]
            ta, tb = _transform(gdata.oMg[pair.first]), _transform(gdata.oMg[pair.second])
            result = coal.CollisionResult()
            hit[i, k] = coal.collide(a.geometry, ta, b.geometry, tb, coal.CollisionRequest(), result) > 0
            dist[i, k] = coal.distance(a.geometry, ta, b.geometry, tb, coal.DistanceRequest(), coal.DistanceResult())
    return qs, np.where(hit, 0.0, np.maximum(dist, 0.0)), hit


def _run(solo12, qs, **kwargs):
    truth = MeshGroundTruth(solo12, **kwargs)
    hits = [truth.update(q) for q in qs]
    return truth, hits


def test_collisions_match_brute_force(solo12, brute):
    qs, _, hit = brute
    assert hit.any() and not hit.all()  # the sample crosses the collision zone
    truth, hits = _run(solo12, qs, distances=False)
    for i, found in enumerate(hits):
        np.testing.assert_array_equal(found, np.flatnonzero(hit[i]))
    summary = truth.summary()
    assert summary.collision_steps == hit.any(axis=1).sum()
    np.testing.assert_array_equal(summary.collision_counts, hit.sum(axis=0))
    assert summary.collided_bodies() == {"FL_LOWER_LEG:FR_LOWER_LEG": int(hit.sum(axis=0).max())}


def test_exact_minimum_with_zero_tolerance(solo12, brute):
    qs, dist, _ = brute
    truth, _ = _run(solo12, qs, cap=0.05, tolerance=0.0)
    summary = truth.summary()
    expected = dist.min(axis=0)
    below = expected < 0.05
    np.testing.assert_allclose(summary.min_distance[below], expected[below], atol=1e-9)
    assert np.all(np.isnan(summary.min_distance[~below]))
    assert summary.min_mesh_distance == pytest.approx(expected.min(), abs=1e-9)
    assert summary.distance_calls < dist.size // 4  # the bounds skipped most exact calls


def test_minimum_within_tolerance(solo12, brute):
    qs, dist, _ = brute
    tol = 2e-3
    truth, _ = _run(solo12, qs, cap=0.05, tolerance=tol)
    summary = truth.summary()
    expected = dist.min(axis=0)
    below = expected < 0.05 - tol
    got = summary.min_distance[below]
    assert np.all(got >= expected[below] - 1e-9)  # a distance measured at some step
    assert np.all(got <= expected[below] + tol + 1e-9)  # no step was closer by more than tol


def test_hull_distance_is_a_lower_bound(solo12, brute):
    qs, dist, hit = brute
    truth = MeshGroundTruth(solo12)
    for i, q in enumerate(qs[::4]):
        pin.updateGeometryPlacements(solo12.model, truth.data, truth.geom_model, truth.geom_data, q)
        hulls = np.array([truth._hull_distance(k) for k in range(len(truth.pair_names))])
        assert np.all(hulls <= dist[4 * i] + 1e-9)


def test_displacement_bound_covers_every_vertex(solo12):
    """δ bounds how far any mesh vertex moves between two configurations (checked on the vertices)."""
    truth = MeshGroundTruth(solo12, distances=False)
    rng = np.random.default_rng(3)
    data = solo12.model.createData()
    gm = solo12.collision_model
    for _ in range(5):
        q0, q1 = rng.uniform(-np.pi, np.pi, (2, 12))
        truth._last = None
        pin.forwardKinematics(solo12.model, truth.data, q0)
        truth._geometry_displacements()
        pin.forwardKinematics(solo12.model, truth.data, q1)
        delta = truth._geometry_displacements()
        for g, obj in enumerate(gm.geometryObjects):
            local = solo12.geometry_vertices(g)  # in the parent joint frame
            moved = []
            for q in (q0, q1):
                pin.forwardKinematics(solo12.model, data, q)
                placement = data.oMi[obj.parentJoint]
                moved.append(local @ placement.rotation.T + placement.translation)
            assert np.linalg.norm(moved[1] - moved[0], axis=1).max() <= delta[g] + 1e-12
