"""The hybrid model: every pair type's Jacobian, composition, files, conservativeness vs meshes."""

import json

import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.backends.numpy_backend import NumpyBackend
from hybrid_collision.build import build_model
from hybrid_collision.model import load_model

from _configs import small_config


@pytest.fixture(scope="module")
def model():
    """A small Solo12 model: capsules + FL shoulder trained, FR/HL/HR mirrored with own offsets
    (tangent-margin calibration only, to keep the suite fast; the shipped model is checked too)."""
    return build_model(small_config(mirror=True), seed=0, progress=False, calibration_search=False)


def _random_q(n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 12))


def test_pairs_and_units(model):
    assert len(model.pair_names) == 24
    assert model.pair_names[-4:] == [f"base_link:{leg}_UPPER_LEG" for leg in ("FL", "FR", "HL", "HR")]
    assert model.units == ["m"] * 20 + ["rad"] * 4
    out = model.evaluate(np.zeros(12))
    assert out.distances.shape == (24,) and out.jacobians.shape == (24, 12)


def test_jacobians_match_finite_differences(model):
    eps = 1e-6
    for q in _random_q(6, seed=1):
        out = model.evaluate(q)
        fd = np.zeros((24, 12))
        for j in range(12):
            dq = np.zeros(12)
            dq[j] = eps
            fd[:, j] = (model.evaluate(q + dq, jacobians=False).distances
                        - model.evaluate(q - dq, jacobians=False).distances) / (2 * eps)
        # capsule rows are smooth except where the witness points switch segment features
        np.testing.assert_allclose(out.jacobians[20:], fd[20:], atol=1e-6)
        np.testing.assert_allclose(out.jacobians[:20], fd[:20], atol=1e-5)


def test_learned_rows_are_the_approximator_gradient(model):
    """The numpy reference backend composes the approximators exactly (the other backends are
    held to it in test_backends.py)."""
    q = _random_q(50, seed=2)
    out = NumpyBackend(model).evaluate(q)
    for k, pair in enumerate(model.learned_pairs, start=20):
        q_r = q[:, pair.indices] * pair.signs
        np.testing.assert_array_equal(out.distances[:, k], pair.approximator.predict(q_r))
        expected = np.zeros((50, 12))
        expected[:, pair.indices] = pair.approximator.gradient(q_r) * pair.signs
        np.testing.assert_array_equal(out.jacobians[:, k], expected)
        others = np.setdiff1d(np.arange(12), pair.indices)
        assert np.all(out.jacobians[:, k][:, others] == 0)


def test_all_pairs_equal_per_pair(model):
    q = _random_q(30, seed=3)
    out = NumpyBackend(model).evaluate(q)
    caps = model.capsule_model.evaluate(q)
    np.testing.assert_array_equal(out.distances[:, :20], caps.distances)
    np.testing.assert_array_equal(out.jacobians[:, :20], caps.jacobians)
    d, jac = out["base_link:HL_UPPER_LEG"]
    np.testing.assert_array_equal(d, out.distances[:, 22])
    np.testing.assert_array_equal(jac, out.jacobians[:, 22])


def test_mirrored_pairs_have_their_own_offset(model):
    fl, fr = model.learned_pairs[0], model.learned_pairs[1]
    assert fr.source == fl.name and list(fr.signs) == [-1.0, 1.0]
    assert fr.approximator is not fl.approximator
    assert fr.approximator.offset != fl.approximator.offset


def test_save_load_identical(model, tmp_path):
    path = model.save(tmp_path / "m.npz")
    again = load_model(path)
    q = _random_q(200, seed=4)
    a, b = model.evaluate(q), again.evaluate(q)
    np.testing.assert_array_equal(a.distances, b.distances)
    np.testing.assert_array_equal(a.jacobians, b.jacobians)
    assert again.pair_names == model.pair_names and again.torque_limit == model.torque_limit
    np.testing.assert_array_equal(again.gains.d0, model.gains.d0)


def _rewrite(path, out, change):
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    change(arrays)
    np.savez(out, **arrays)
    return out


def test_corrupt_and_incompatible_files(model, tmp_path):
    path = model.save(tmp_path / "m.npz")
    raw = path.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(hc.ModelFileError, match="corrupt"):
        load_model(truncated)

    def tamper(arrays):
        arrays["gains_ke"] = arrays["gains_ke"] * 2

    with pytest.raises(hc.ModelFileError, match="checksum"):
        load_model(_rewrite(path, tmp_path / "tampered.npz", tamper))

    def version(arrays):
        meta = json.loads(str(arrays["meta"]))
        meta["format_version"] = 99
        arrays["meta"] = np.array(json.dumps(meta))

    with pytest.raises(hc.ModelFileError, match="format version 99"):
        load_model(_rewrite(path, tmp_path / "v99.npz", version))

    def other_robot(arrays):
        from hybrid_collision.files import state_digest as _digest

        meta = json.loads(str(arrays["meta"]))
        meta["robot"]["example_robot_data"] = "solo8"
        rest = {k: v for k, v in arrays.items() if k != "meta"}
        meta["sha256"] = _digest(meta, rest)
        arrays["meta"] = np.array(json.dumps(meta))

    with pytest.raises(hc.ModelFileError, match="incompatible"):
        load_model(_rewrite(path, tmp_path / "solo8.npz", other_robot))
    with pytest.raises(hc.ModelFileError, match="no model"):
        load_model(tmp_path / "missing.npz")
    not_model = tmp_path / "x.npz"
    np.savez(not_model, a=np.zeros(3))
    with pytest.raises(hc.ModelFileError, match="meta"):
        load_model(not_model)


def _mesh_collisions(robot, model, q_all):
    """(N, P) exact mesh collision of every modelled pair (capsule and learned), via coal."""
    geom = pin.GeometryModel()
    owners = []  # for each geometry pair of the reduced model: the model pair index
    bodies = {}
    for k, name in enumerate(model.pair_names):
        a, b = name.split(":")
        ids_a = [g for body in a.split("+") for g in robot.body_geometry_ids(body)]
        ids_b = [g for body in b.split("+") for g in robot.body_geometry_ids(body)]
        for ga in ids_a:
            for gb in ids_b:
                for gid in (ga, gb):
                    if gid not in bodies:
                        bodies[gid] = geom.addGeometryObject(robot.collision_model.geometryObjects[gid])
                geom.addCollisionPair(pin.CollisionPair(bodies[ga], bodies[gb]))
                owners.append(k)
    data, geom_data = robot.model.createData(), pin.GeometryData(geom)
    owners = np.array(owners)
    hits = np.zeros((len(q_all), len(model.pair_names)), dtype=bool)
    for i, q in enumerate(q_all):
        pin.computeCollisions(robot.model, data, geom, geom_data, q, False)
        res = np.array([r.isCollision() for r in geom_data.collisionResults])
        np.logical_or.at(hits[i], owners[res], True)
    return hits


@pytest.mark.parametrize("n", [2000])
def test_conservative_against_meshes(model, n):
    """Every configuration in exact mesh collision for a modelled pair has that pair's d ≤ 0."""
    q = _random_q(n, seed=5)
    hits = _mesh_collisions(model.robot, model, q)
    d = model.evaluate(q, jacobians=False).distances
    assert hits[:, :20].any() and hits[:, 20:].any()  # the sample reaches both kinds of collision
    missed = hits & (d > 0)
    assert not missed.any(), [(model.pair_names[k], q[i]) for i, k in np.argwhere(missed)[:5]]


def test_builtin_model_is_conservative_on_10000_configurations():
    """The shipped model: every configuration in exact mesh collision for a modelled pair has that
    pair's model distance ≤ 0 (and so some distance ≤ 0), on 10 000 uniform configurations."""
    model = hc.load_model("solo12")
    q = _random_q(10_000, seed=11)
    hits = _mesh_collisions(model.robot, model, q)
    d = model.evaluate(q, jacobians=False).distances
    capsule_rows = np.array(model.units) == "m"
    assert hits[:, capsule_rows].sum() > 100 and hits[:, ~capsule_rows].sum() > 1000
    missed = hits & (d > 0)
    assert not missed.any(), [(model.pair_names[k], q[i]) for i, k in np.argwhere(missed)[:5]]
    assert np.all((d <= 0).any(axis=1)[hits.any(axis=1)])
