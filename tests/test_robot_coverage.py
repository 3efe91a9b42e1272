"""benchmarks/robot_coverage.py: its robot-level counts (missed collisions, free configurations
called colliding, per-row lost range) on a tiny Solo12 config equal the ones computed here from
coal's own collision test, geometry pair by geometry pair, with the body pairs found here from
the kinematic tree (independently of the benchmark and of ``init``)."""

import importlib.util
import sys
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from _configs import TINY_FL_SHOULDER_TOML, solo12_toml_head
from hybrid_collision.build import build_model
from hybrid_collision.config import parse_config

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "robot_coverage.py"
_spec = importlib.util.spec_from_file_location("robot_coverage", _PATH)
coverage = importlib.util.module_from_spec(_spec)
sys.modules["robot_coverage"] = coverage  # its dataclasses look their module up there
_spec.loader.exec_module(coverage)

TINY = solo12_toml_head("tiny_coverage") + """
[[capsule_pairs]]
a = "FL_LOWER_LEG"
b = "FR_LOWER_LEG"

[[capsule_pairs]]
a = "FL_SHOULDER"
b = "FR_UPPER_LEG"
""" + TINY_FL_SHOULDER_TOML


@pytest.fixture(scope="module")
def tiny():
    import tomllib

    config = parse_config(tomllib.loads(TINY))
    model = build_model(config, progress=False).set_backend("numpy")
    return config, model


def _independent_counts(robot, config, model, q):
    """The same counts from coal.collide on every geometry pair of every two bodies (joints with
    collision geometry) that are not parent and child."""
    model_, geom = robot.model, robot.collision_model
    by_joint: dict[int, list[int]] = {}
    for g, obj in enumerate(geom.geometryObjects):
        by_joint.setdefault(int(obj.parentJoint), []).append(g)
    joints = sorted(by_joint)
    pairs = [(i, j) for n, i in enumerate(joints) for j in joints[n + 1:]
             if model_.parents[j] != i and model_.parents[i] != j]
    data, gdata = model_.createData(), pin.GeometryData(geom)
    request = coal.CollisionRequest()
    mesh = np.zeros((len(q), len(pairs)), dtype=bool)
    for s, qs in enumerate(q):
        pin.updateGeometryPlacements(model_, data, geom, gdata, qs)
        tf = [coal.Transform3s(m.rotation, m.translation) for m in gdata.oMg]
        for p, (i, j) in enumerate(pairs):
            mesh[s, p] = any(coal.collide(geom.geometryObjects[a].geometry, tf[a], geom.geometryObjects[b].geometry,
                                          tf[b], request, coal.CollisionResult())
                             for a in by_joint[i] for b in by_joint[j])
    mesh &= ~mesh.all(axis=0)  # pairs touching in every configuration are left out
    d = model.evaluate(q, jacobians=False).distances
    rows = [[(a, b)] for a, b in ((c.body_a, c.body_b) for c in config.capsule_pairs)]
    rows += [[(a, b) for a in c.bodies_a for b in c.bodies_b] for c in config.joint_space_pairs]
    rows = [{frozenset((robot.body_joint(a), robot.body_joint(b))) for a, b in r} for r in rows]
    missed = np.zeros(len(q), dtype=bool)
    per_pair = np.zeros(len(pairs), dtype=int)
    for s in range(len(q)):
        for p, (i, j) in enumerate(pairs):
            if mesh[s, p] and not any(d[s, r] <= 0 and frozenset((i, j)) in rows[r] for r in range(len(rows))):
                missed[s] = True
                per_pair[p] += 1
    free = ~mesh.any(axis=1)
    lost = {}
    for r, name in enumerate(model.pair_names):
        own = [p for p, (i, j) in enumerate(pairs) if frozenset((i, j)) in rows[r]]
        row_free = ~mesh[:, own].any(axis=1)
        lost[name] = 100.0 * np.mean(d[row_free, r] <= 0)
    return {"lost": lost, "n_pairs": len(pairs), "colliding": int((~free).sum()), "missed": int(missed.sum()),
            "free": int(free.sum()), "free_called_colliding": int((free & (d <= 0).any(axis=1)).sum()),
            "per_pair_missed": sorted(per_pair[per_pair > 0].tolist())}


def test_counts_agree_with_an_independent_coal_check(tiny):
    config, model = tiny
    robot = model.robot
    q = coverage.random_configurations(robot, 150, seed=5)
    check = coverage.coverage_check(coverage.BodyPairChecker(robot), config, model, q)
    expected = _independent_counts(robot, config, model, q)
    assert len(coverage.BodyPairChecker(robot).names) == expected["n_pairs"]
    got = {"colliding": check.colliding, "missed": check.missed, "free": check.free,
           "free_called_colliding": check.free_called_colliding}
    assert got == {k: expected[k] for k in got}
    assert sorted(check.pair_missed.values()) == expected["per_pair_missed"]
    # a 3-row model of a robot whose legs reach the base everywhere: it must miss collisions
    assert check.missed > 0 and "base_link:FR_UPPER_LEG" in check.unmodelled
    assert check.row_lost_pct == pytest.approx(expected["lost"], abs=1e-12)
    assert 0 < check.free_called_colliding < check.free


def test_a_row_covering_its_pair_is_never_missed_where_it_reads_colliding(tiny):
    """The FL shoulder row covers base_link:FL_UPPER_LEG: wherever it reads ≤ 0 that pair is not
    missed, and a pair that no row covers is missed whenever it collides."""
    config, model = tiny
    robot = model.robot
    checker = coverage.BodyPairChecker(robot)
    q = coverage.random_configurations(robot, 120, seed=6)
    check = coverage.coverage_check(checker, config, model, q)
    mesh = checker(q)
    k = checker.names.index("base_link:FL_UPPER_LEG")
    row = model.evaluate(q, jacobians=False)["base_link:FL_UPPER_LEG"][0]
    assert check.pair_missed.get("base_link:FL_UPPER_LEG", 0) == int(np.sum(mesh[:, k] & (row > 0)))
    u = checker.names.index("base_link:HR_UPPER_LEG")
    assert check.pair_missed.get("base_link:HR_UPPER_LEG", 0) == int(mesh[:, u].sum()) > 0
