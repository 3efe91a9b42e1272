"""CollisionOracle against coal called directly on the placed meshes; pickling; jobs."""

import pickle

import coal
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.presets import solo12_shoulder


@pytest.fixture(scope="module")
def solo():
    return hc.load_robot("solo12")


def coal_direct(robot, pair, qr, distance=False):
    """Reference: every A×B geometry pair through coal.collide / coal.distance."""
    gm = robot.collision_model
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    out = []
    for q in pair.full_q(qr):
        pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
        hit, dmin = False, np.inf
        for a in pair.geometry_ids_a:
            for b in pair.geometry_ids_b:
                ga, gb = gm.geometryObjects[a].geometry, gm.geometryObjects[b].geometry
                ta, tb = gdata.oMg[a], gdata.oMg[b]
                if distance:
                    res = coal.DistanceResult()
                    coal.distance(ga, coal.Transform3s(ta.rotation, ta.translation),
                                  gb, coal.Transform3s(tb.rotation, tb.translation), coal.DistanceRequest(), res)
                    dmin = min(dmin, res.min_distance)
                else:
                    res = coal.CollisionResult()
                    coal.collide(ga, coal.Transform3s(ta.rotation, ta.translation),
                                 gb, coal.Transform3s(tb.rotation, tb.translation), coal.CollisionRequest(), res)
                    hit |= res.isCollision()
        out.append(dmin if distance else hit)
    return np.array(out)


@pytest.mark.parametrize("dims", [2, 3])
def test_collision_matches_coal(solo, dims):
    pair = solo12_shoulder(solo, "FL", dims)
    oracle = CollisionOracle(pair)
    qr = pair.uniform(400, np.random.default_rng(dims))
    got = oracle.in_collision(qr)
    assert oracle.calls == 400
    want = coal_direct(solo, pair, qr)
    assert np.array_equal(got, want)
    assert 0.1 < got.mean() < 0.9  # both labels present in the box


def test_distance_matches_coal(solo):
    pair = solo12_shoulder(solo, "FL", 2)
    oracle = CollisionOracle(pair)
    qr = pair.uniform(30, np.random.default_rng(5))
    d = oracle.distance(qr)
    want = coal_direct(solo, pair, qr, distance=True)
    assert np.allclose(d, np.maximum(want, 0.0), atol=1e-9)
    assert np.all(d[oracle.in_collision(qr)] <= 1e-9)
    assert np.all(d[~oracle.in_collision(qr)] > 0)


def test_pickle_and_jobs(solo):
    pair = solo12_shoulder(solo, "HR", 3)
    oracle = CollisionOracle(pair, jobs=1)
    qr = pair.uniform(1500, np.random.default_rng(1))
    ref = oracle.in_collision(qr)
    clone = pickle.loads(pickle.dumps(oracle))
    assert np.array_equal(clone.in_collision(qr), ref)
    par = CollisionOracle(pair, jobs=2, chunk_size=300)
    assert np.array_equal(par.in_collision(qr), ref)
    assert par.calls == 1500


def test_bad_input(solo):
    pair = solo12_shoulder(solo, "FL", 2)
    for bad in (0, 1.5, "2", True):
        with pytest.raises(InputError, match="jobs must be a positive integer"):
            CollisionOracle(pair, jobs=bad)
    with pytest.raises(InputError, match="chunk_size must be a positive integer"):
        CollisionOracle(pair, chunk_size=-1)
    oracle = CollisionOracle(pair)
    with pytest.raises(InputError, match="NaN"):
        oracle.in_collision([[0.0, np.nan]])
    with pytest.raises(InputError, match="shape"):
        oracle.in_collision(np.zeros((3, 3)))
    with pytest.raises(InputError):
        CollisionOracle("not a pair")


def test_threads_do_not_change_the_answer(solo):
    """Pinocchio's threads check the configurations of one batch in parallel: the same labels
    (against coal called directly) for 1, 2 or 3 threads, small batches included."""
    from hybrid_collision.jointspace.oracle import _LocalOracle

    pair = solo12_shoulder(solo, "FR", 3)
    qr = pair.uniform(300, np.random.default_rng(7))
    want = coal_direct(solo, pair, qr)
    for threads in (1, 2, 3):
        local = _LocalOracle(pair, threads)
        assert np.array_equal(local.in_collision(qr), want), threads
        assert np.array_equal(local.in_collision(qr[:5]), want[:5]), threads
    with pytest.raises(InputError, match="threads must be a positive integer"):
        _LocalOracle(pair, 0)
