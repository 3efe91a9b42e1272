"""Several capsules per body: coverage of real meshes, one smooth row per capsule pair (distance vs
coal, Jacobian vs finite differences, generated C vs Python), row names, model file, config errors,
and a robot-level check against exact coal mesh collision."""

import json

import coal
import numpy as np
import pinocchio as pin
import pytest

import hybrid_collision as hc
from hybrid_collision.build import build_capsule_model
from hybrid_collision.capsules.fit import (
    MIN_SAVING,
    coverage_margin,
    fit_body_capsules,
    fit_capsule,
    fit_capsules,
    union_coverage_margin,
    union_volume,
)
from hybrid_collision.capsules.model import CapsulePair, capsules_of
from hybrid_collision.codegen.bench import MeshDistances
from hybrid_collision.config import parse_config
from hybrid_collision.errors import ConfigError, HybridCollisionError, InputError

PANDA_OTHERS = ["panda_link0", "panda_link1", "panda_link2", "panda_link3", "panda_link4"]


@pytest.fixture(scope="module")
def panda():
    return hc.load_robot("panda")


def panda_config(link7_count: int = 2, link1_count: int = 1, **extra):
    data = {"name": "panda_multi", "robot": {"example_robot_data": "panda"},
            "capsule_pairs": [{"a": "panda_link7", "b": b, **extra} for b in PANDA_OTHERS], "capsules": {}}
    for body, count in (("panda_link7", link7_count), ("panda_link1", link1_count)):
        if count > 1:
            data["capsules"][body] = {"count": count}
    return parse_config(data)


@pytest.fixture(scope="module")
def panda_model(panda):
    """link7 (with the hand) in 2 capsules, link1 in 2, the other links in 1."""
    return build_capsule_model(panda_config(2, 2), panda).set_backend("numpy")


def _surface_points(robot, body: str, per_triangle: int = 3, seed: int = 0) -> np.ndarray:
    """Vertices plus random points on every triangle of every collision mesh of ``body`` (link frame)."""
    rng = np.random.default_rng(seed)
    frame = robot.model.frames[robot.body_frame_id(body)].placement
    out = [robot.body_vertices(body)]
    for gid in robot.body_geometry_ids(body):
        obj = robot.collision_model.geometryObjects[gid]
        geom = obj.geometry
        if not hasattr(geom, "tri_indices"):
            continue
        verts = np.asarray(geom.vertices())
        tris = np.array([[t[0], t[1], t[2]] for t in (geom.tri_indices(i) for i in range(geom.num_tris))])
        w = rng.dirichlet(np.ones(3), size=(len(tris), per_triangle))
        pts = np.einsum("tkc,tcx->tkx", w, verts[tris]).reshape(-1, 3)
        in_joint = pts @ obj.placement.rotation.T + obj.placement.translation
        out.append((in_joint - frame.translation) @ frame.rotation)
    return np.vstack(out)


def _inside_union(capsules, points) -> np.ndarray:
    """Largest gap over points of (distance to the nearest capsule surface), computed directly."""
    gaps = []
    for c in capsules:
        ab = c.b - c.a
        u = np.clip((points - c.a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
        gaps.append(np.linalg.norm(points - (c.a + u[:, None] * ab), axis=1) - c.radius)
    return np.min(gaps, axis=0)


@pytest.mark.parametrize("robot_name, body, count", [("panda", "panda_link7", 2), ("panda", "panda_link7", 3),
                                                      ("panda", "panda_hand", 2), ("solo12", "FL_LOWER_LEG", 2),
                                                      ("g1", "torso_link", 2)])
def test_union_covers_every_vertex_and_every_face(robot_name, body, count):
    robot = hc.load_robot(robot_name)
    vertices = robot.body_vertices(body)
    caps = fit_capsules(vertices, count)
    assert len(caps) == count
    points = _surface_points(robot, body)
    assert np.max(_inside_union(caps, points)) <= 1e-9  # the faces between vertices too
    # each vertex is in some capsule: coverage_margin of that vertex alone ≤ 0
    best = np.argmin(np.stack([[coverage_margin(c, v[None]) for v in vertices[::7]] for c in caps]), axis=0)
    assert all(coverage_margin(caps[k], v[None]) <= 1e-12 for k, v in zip(best, vertices[::7]))
    assert union_volume(caps) < fit_capsule(vertices).volume
    from hybrid_collision.capsules import fit

    fit._FIT_CACHE.clear()  # a fit from scratch: deterministic
    again = fit_capsules(vertices, count)
    assert all(np.array_equal(x.a, y.a) and np.array_equal(x.b, y.b) and x.radius == y.radius
               for x, y in zip(caps, again))


def test_fits_are_cached_per_cloud_and_parameters_and_cannot_be_edited(panda):
    from hybrid_collision.capsules import fit

    vertices = panda.body_geometry_vertices("panda_link7")
    first = fit_body_capsules(vertices, 3, 0.05)
    with pytest.raises(ValueError, match="read-only"):  # a caller cannot edit the cached capsules
        first[0].a[:] = 99.0
    second = fit_body_capsules(vertices, 3, 0.05)
    fit._FIT_CACHE.clear()
    fresh = fit_body_capsules(vertices, 3, 0.05)
    assert len(second) == len(fresh) and all(
        np.array_equal(x.a, y.a) and np.array_equal(x.b, y.b) and x.radius == y.radius for x, y in zip(second, fresh))
    # other parameters, or moved vertices, are another fit
    assert len(fit_body_capsules(vertices, 1, 0.05)) == 1
    moved = fit_body_capsules([v + [0.01, 0.0, 0.0] for v in vertices], 3, 0.05)
    assert all(np.allclose(x.a, y.a + [0.01, 0.0, 0.0], atol=1e-3) for x, y in zip(moved, fresh))


def test_union_volume_matches_a_grid_count():
    from hybrid_collision.capsules.capsule import Capsule

    caps = [Capsule([0, 0, 0], [0.1, 0, 0], 0.03), Capsule([0.08, 0, 0], [0.08, 0.1, 0], 0.02)]
    axis = np.linspace(-0.04, 0.14, 181)
    grid = np.stack(np.meshgrid(axis, axis, np.linspace(-0.04, 0.04, 81), indexing="ij"), -1).reshape(-1, 3)
    inside = _inside_union(caps, grid) <= 0
    cell = (axis[1] - axis[0]) ** 2 * 0.001
    assert union_volume(caps) == pytest.approx(inside.sum() * cell, rel=0.02)
    assert union_volume(caps[:1]) == caps[0].volume


def test_fit_body_capsules_chooses_k_by_the_volume_it_saves(panda, solo12):
    link7 = fit_body_capsules(panda.body_vertices("panda_link7"), max_count=3)
    assert len(link7) == 2  # link7 + hand: 2 capsules save > MIN_SAVING, a third does not
    v1 = fit_capsule(panda.body_vertices("panda_link7")).volume
    assert union_volume(link7) <= (1 - MIN_SAVING) * v1
    for body in ("FL_UPPER_LEG", "FL_LOWER_LEG"):
        assert len(fit_body_capsules(solo12.body_vertices(body))) == 1
    assert len(fit_body_capsules(panda.body_vertices("panda_link7"), max_count=1)) == 1
    with pytest.raises(InputError, match="max_count"):
        fit_body_capsules(panda.body_vertices("panda_link7"), max_count=0)
    with pytest.raises(InputError, match="min_saving"):
        fit_body_capsules(panda.body_vertices("panda_link7"), min_saving=1.5)


def test_row_names_and_gains(panda_model):
    names = panda_model.pair_names
    assert len(names) == 2 * 2 + 4 * 2
    assert names[:2] == ["panda_link7#0:panda_link0", "panda_link7#1:panda_link0"]
    assert names[2:6] == ["panda_link7#0:panda_link1#0", "panda_link7#0:panda_link1#1",
                          "panda_link7#1:panda_link1#0", "panda_link7#1:panda_link1#1"]
    solo = hc.build_capsule_model(hc.load_config("solo12_paper"))
    assert solo.pair_names[0] == "FL_UPPER_LEG:FR_UPPER_LEG"  # one capsule each: name unchanged
    from hybrid_collision.codegen.naming import c_string

    assert all(c_string(n, "pair name") == f'"{n}"' for n in names)  # '#' is kept as is
    gains = build_capsule_model(panda_config(2, 1, d0=0.07, ke=30.0), hc.load_robot("panda")).gains
    assert np.all(gains.d0 == 0.07) and np.all(gains.ke == 30.0) and len(gains.d0) == 10


def _coal_capsule(robot, data, body, capsule):
    frame = robot.body_frame_id(body)
    rotation, center = capsule.frame()
    world = data.oMf[frame] * pin.SE3(rotation, center)
    return coal.Capsule(capsule.radius, capsule.length), coal.Transform3s(world.rotation, world.translation)


def test_each_row_distance_equals_coal(panda, panda_model):
    rng = np.random.default_rng(3)
    q = rng.uniform(panda.lower_limits, panda.upper_limits, (30, panda.nq))
    d = panda_model.evaluate(q, jacobians=False).distances
    data = panda.model.createData()
    checked = 0
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(panda.model, data, qi)
        for k, row in enumerate(panda_model.capsule_pairs):
            cap_a = capsules_of(panda_model.capsules[row.body_a])[row.index_a or 0]
            cap_b = capsules_of(panda_model.capsules[row.body_b])[row.index_b or 0]
            ga, ta = _coal_capsule(panda, data, row.body_a, cap_a)
            gb, tb = _coal_capsule(panda, data, row.body_b, cap_b)
            exact = coal.distance(ga, ta, gb, tb, coal.DistanceRequest(), coal.DistanceResult())
            if exact > 1e-6:  # coal's distance is exact while apart
                assert d[i, k] == pytest.approx(exact, abs=1e-7)
                checked += 1
            else:
                assert d[i, k] <= 1e-6
    assert checked > 100


def test_jacobians_match_finite_differences(panda, panda_model):
    rng = np.random.default_rng(4)
    eps = 1e-6
    for q in rng.uniform(panda.lower_limits, panda.upper_limits, (4, panda.nq)):
        out = panda_model.evaluate(q)
        fd = np.empty_like(out.jacobians)
        for j in range(q.size):
            dq = np.zeros(q.size)
            dq[j] = eps
            fd[:, j] = (panda_model.evaluate(q + dq, jacobians=False).distances
                        - panda_model.evaluate(q - dq, jacobians=False).distances) / (2 * eps)
        assert np.max(np.abs(out.jacobians - fd)) < 1e-6


def test_generated_c_equals_python(panda, panda_model, tmp_path):
    from hybrid_collision.codegen import generate_c

    lib = generate_c(panda_model, tmp_path)
    assert list(lib.pair_names) == panda_model.pair_names
    rng = np.random.default_rng(5)
    q = rng.uniform(panda.lower_limits, panda.upper_limits, (20, panda.nq))
    v = rng.normal(size=q.shape)
    ref = panda_model.evaluate(q)
    out = lib.evaluate(q)
    assert np.max(np.abs(out.distances - ref.distances)) < 1e-12
    assert np.max(np.abs(out.jacobians - ref.jacobians)) < 1e-10
    c_model = build_capsule_model(panda_config(2, 2), panda).set_backend("c")
    assert np.allclose(c_model.safety_torque(q, v), panda_model.safety_torque(q, v), atol=1e-9)


def test_model_file_holds_several_capsules_and_old_files_load(panda_model, tmp_path):
    path = panda_model.save(tmp_path / "multi.npz")
    meta = json.loads(str(np.load(path)["meta"]))
    assert meta["format_version"] == 2 and isinstance(meta["capsules"]["panda_link7"], list)
    loaded = hc.load_model(path, backend="numpy")
    assert loaded.pair_names == panda_model.pair_names
    assert loaded.content_digest() == panda_model.content_digest()
    q = np.zeros(panda_model.nq)
    assert np.array_equal(loaded.evaluate(q).distances, panda_model.evaluate(q).distances)
    single = build_capsule_model(panda_config(1, 1), panda_model.robot)
    meta1 = json.loads(str(np.load(single.save(tmp_path / "single.npz"))["meta"]))
    assert meta1["format_version"] == 1 and meta1["capsule_pairs"][0] == ["panda_link7", "panda_link0"]
    shipped = hc.load_model("solo12", backend="numpy")  # a format-1 file: one capsule per body, names A:B
    assert shipped.pair_names[0] == "FL_SHOULDER:FR_UPPER_LEG" and not any("#" in n for n in shipped.pair_names)
    # a row missing from a body pair would leave part of a body unchecked
    rows = [r for r in panda_model.capsule_pairs if r.name != "panda_link7#1:panda_link0"]
    with pytest.raises(HybridCollisionError, match=r"lacks the rows \['panda_link7#1:panda_link0'\]"):
        hc.HybridCollisionModel("x", panda_model.robot, panda_model.robot_source, rows, panda_model.capsules, [],
                                type(panda_model.gains)(*(np.full(len(rows), 0.05) for _ in range(3))))
    with pytest.raises(HybridCollisionError, match="needs an index from 0 to 1"):
        hc.HybridCollisionModel("x", panda_model.robot, panda_model.robot_source,
                                [CapsulePair("panda_link7", "panda_link0")], panda_model.capsules, [],
                                type(panda_model.gains)(*(np.full(1, 0.05) for _ in range(3))))


@pytest.mark.parametrize("value, message", [
    (0, "count must be a whole number from 1 to 8"),
    (-2, "count must be a whole number from 1 to 8"),
    (True, "got True"),
    ("two", "got 'two'; write e.g. count = 2"),
    (2.0, "got 2.0"),
    (1000, "got 1000"),
])
def test_bad_count_is_refused(value, message):
    data = {"name": "x", "robot": {"example_robot_data": "panda"},
            "capsule_pairs": [{"a": "panda_link7", "b": "panda_link1"}], "capsules": {"panda_link7": {"count": value}}}
    with pytest.raises(ConfigError, match=r"\[capsules\.panda_link7\]\.count") as err:
        parse_config(data)
    assert message in str(err.value)


def test_capsule_table_errors_and_explicit_list(panda):
    base = {"name": "x", "robot": {"example_robot_data": "panda"},
            "capsule_pairs": [{"a": "panda_link7", "b": "panda_link1"}]}
    with pytest.raises(ConfigError, match=r"'a' in \[capsules.panda_link7\] \(with count, the capsules are fitted"):
        parse_config({**base, "capsules": {"panda_link7": {"count": 2, "a": [0, 0, 0]}}})
    with pytest.raises(ConfigError, match=r"unknown key\(s\) 'counts'.*allowed keys: a, b, count, radius"):
        parse_config({**base, "capsules": {"panda_link7": {"counts": 2}}})
    with pytest.raises(ConfigError, match=r"'r' in \[\[capsules.panda_link7\]\] #2"):
        parse_config({**base, "capsules": {"panda_link7": [{"a": [0, 0, 0], "b": [0, 0, 0.1], "radius": 0.05},
                                                           {"a": [0, 0, 0], "b": [0, 0, 0.1], "r": 0.05}]}})
    with pytest.raises(ConfigError, match=r"must be 1 to 8 tables"):
        parse_config({**base, "capsules": {"panda_link7": []}})
    two = [{"a": [0, 0, 0.05], "b": [0, 0, 0.1], "radius": 0.06}, {"a": [0, 0, 0.1], "b": [0, 0, 0.2], "radius": 0.09}]
    model = build_capsule_model(parse_config({**base, "capsules": {"panda_link7": two}}), panda)
    assert model.pair_names == ["panda_link7#0:panda_link1", "panda_link7#1:panda_link1"]
    assert [c.radius for c in model.capsules["panda_link7"]] == [0.06, 0.09]


def test_k2_calls_fewer_free_configurations_colliding_and_misses_none(panda):
    """Exact coal on the meshes as ground truth: link7 + hand against links 0–4."""
    q = np.random.default_rng(0).uniform(panda.lower_limits, panda.upper_limits, (1500, panda.nq))
    one = build_capsule_model(panda_config(1, 1), panda).set_backend("numpy")
    mesh = MeshDistances(one)
    truth = np.array([mesh(x) for x in q]) <= 0  # (N, 5), one column per body pair
    free = ~truth.any(axis=1)
    assert truth.any(axis=1).sum() > 10  # the check sees collisions

    def called(model):
        d = model.evaluate(q, jacobians=False).distances
        out = np.zeros_like(truth)
        for k, row in enumerate(model.capsule_pairs):
            out[:, PANDA_OTHERS.index(row.body_b)] |= d[:, k] <= 0
        return out

    fp = {}
    for count in (1, 2):
        pred = called(build_capsule_model(panda_config(count, 1), panda).set_backend("numpy"))
        assert not np.any(truth & ~pred), f"k = {count} misses a collision"
        fp[count] = int((free & pred.any(axis=1)).sum())
    assert fp[2] < fp[1]


def test_a_body_of_several_geometries_gets_one_capsule_per_geometry_where_that_is_tighter():
    """A thin box (a shin) with a sphere at its end (a foot), as go1's calf: the hull cut mixes the
    two; grouped by geometry, the box gets the capsule of its cross-section's half-diagonal and the
    sphere one of its own radius (up to the circumscribed points of the primitive)."""
    from hybrid_collision.robot import _sphere

    half = np.array([0.1, 0.008, 0.008])
    box = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    foot = _sphere(0.02) + [0.1, 0.0, 0.0]
    caps = fit_capsules([box, foot], 2)
    radii = sorted(c.radius for c in caps)
    assert radii[0] == pytest.approx(np.hypot(0.008, 0.008), rel=5e-3)  # min volume may trade length for radius
    assert 0.02 <= radii[1] <= 0.021
    whole = np.vstack([box, foot])
    assert union_coverage_margin(caps, whole) <= 1e-12
    assert union_volume(caps) < union_volume(fit_capsules(whole, 2))  # the hull cut of one cloud is looser
    assert fit_capsules([box, foot], 1)[0].radius == pytest.approx(fit_capsule(whole).radius)


def test_two_capsules_of_a_flat_body_lie_side_by_side():
    """G1's torso shell is a flat box (15 × 22 × 32 cm): one capsule wraps its cross-section's
    half-diagonal; the best two lie side by side (a cut across the 22 cm side) and overlap, so
    the cut is chosen by the union's volume, not by the sum of the two (which counts the overlap
    twice and favours a cut across the length, saving ~3 % instead of ~20 %)."""
    shell = hc.load_robot("g1").body_geometry_vertices("torso_link")[0]
    one = fit_capsule(shell)
    two = fit_capsules(shell, 2)
    assert union_coverage_margin(two, shell) <= 1e-12
    assert union_volume(two) <= 0.85 * one.volume
    assert all(c.radius < 0.8 * one.radius for c in two)
