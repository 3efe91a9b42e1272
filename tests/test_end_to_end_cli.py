"""End to end through the real ``hybrid-collision`` command: ``build`` a tiny config (two capsule
pairs and one small learned shoulder pair), then ``evaluate``, ``codegen --compile``, ``simulate``
and ``bench`` on the file it wrote — each a subprocess of the installed console script.

Every JSON value checked is compared with a computation outside the command under test: the numpy
reference model loaded in this process, a C harness of our own compiled with gcc against the
emitted sources, exact mesh collisions from coal through Pinocchio, counts taken from the robot
and the config written here, or the documented step count ``duration / dt + 1``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _configs import TINY_FL_SHOULDER_TOML, solo12_toml_head

import hybrid_collision as hc

#: The console script of this environment (``python -m hybrid_collision`` where it is missing).
_SCRIPT = Path(sys.executable).with_name("hybrid-collision")
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "hybrid_collision"]

CAPSULE_PAIRS = [("FL_LOWER_LEG", "FR_LOWER_LEG"), ("HL_LOWER_LEG", "HR_LOWER_LEG")]
LEARNED = "base_link:FL_UPPER_LEG"
PAIR_NAMES = [f"{a}:{b}" for a, b in CAPSULE_PAIRS] + [LEARNED]

TINY_TOML = solo12_toml_head("tiny_solo") + "".join(f'\n[[capsule_pairs]]\na = "{a}"\nb = "{b}"\n' for a, b in CAPSULE_PAIRS) + TINY_FL_SHOULDER_TOML


def run_cli(*argv):
    """Run the real command: exit code 0, no traceback, one JSON object on stdout."""
    return run_cli_together([argv])[0]


def run_cli_together(commands):
    """Run several commands at once (CI has two cores); each must exit 0 and print JSON. The
    environment is this process's (so the suite's kernel cache folder), without a backend override:
    the commands run on their default backend."""
    env = {k: v for k, v in os.environ.items() if k != "HYBRID_COLLISION_BACKEND"}
    procs = [subprocess.Popen([*COMMAND, *map(str, argv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=env) for argv in commands]
    results = []
    for argv, p in zip(commands, procs):
        stdout, stderr = p.communicate(timeout=300)
        assert p.returncode == 0, f"{list(map(str, argv))}: exit {p.returncode}\n{stderr[-3000:]}"
        assert "Traceback" not in stderr
        results.append(json.loads(stdout))
    return results


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("e2e")


@pytest.fixture(scope="module")
def built(workdir):
    """``hybrid-collision build tiny.toml -o tiny.npz --json`` → (model path, its JSON summary)."""
    config = workdir / "tiny.toml"
    config.write_text(TINY_TOML)
    path = workdir / "tiny.npz"
    summary = run_cli("build", config, "-o", path, "--json")
    return path, summary


@pytest.fixture(scope="module")
def reference(built):
    """The built file, loaded on the numpy reference backend in this process."""
    return hc.load_model(built[0], backend="numpy")


def _configurations(n, seed):
    """Random configurations; in the first half the right legs mirror the left ones (HAA negated,
    HFE and KFE equal, plus noise), which brings the lower legs together: the capsule pairs are
    close or penetrating there."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 12))
    m = n // 2
    for left, right in ((0, 3), (6, 9)):
        q[:m, right] = -q[:m, left] + rng.normal(0, 0.1, m)
        q[:m, right + 1:right + 3] = q[:m, left + 1:left + 3] + rng.normal(0, 0.1, (m, 2))
    return q


def _collides(robot, bodies_a, bodies_b, q):
    """Exact mesh collision (coal via Pinocchio) of two body groups at each row of q."""
    geom = pin.GeometryModel()
    ids = {}
    for body in (*bodies_a, *bodies_b):
        for g in robot.body_geometry_ids(body):
            ids[g] = geom.addGeometryObject(robot.collision_model.geometryObjects[g])
    for a in (g for b in bodies_a for g in robot.body_geometry_ids(b)):
        for b in (g for b2 in bodies_b for g in robot.body_geometry_ids(b2)):
            geom.addCollisionPair(pin.CollisionPair(ids[a], ids[b]))
    data, gdata = robot.model.createData(), pin.GeometryData(geom)
    return np.array([pin.computeCollisions(robot.model, data, geom, gdata, qi, True) for qi in q])


# ----------------------------------------------------------------------------- build


def test_build_writes_the_configured_model(built, reference):
    path, summary = built
    assert Path(summary["path"]).resolve() == path.resolve() and path.is_file()
    assert summary["pair_names"] == PAIR_NAMES
    assert reference.pair_names == PAIR_NAMES and reference.units == ["m", "m", "rad"]
    np.testing.assert_array_equal(reference.gains.d0, [0.05, 0.05, 0.2])
    np.testing.assert_array_equal(reference.gains.ke, [60.0, 60.0, 20.0])
    assert reference.torque_limit == 2.7
    (learned,) = reference.learned_pairs
    assert list(learned.joints) == ["FL_HAA", "FL_HFE"] and learned.approximator.architecture == "[4,4,1]"
    # the summary reports the offset the file holds
    assert summary["info"]["pairs"][LEARNED]["offset"] == learned.approximator.offset > 0


def test_built_model_is_conservative_against_meshes(reference):
    """What build promises: every configuration whose meshes collide has that pair's d ≤ 0
    (capsule pairs: q pushed together; learned pair: (HAA, HFE) uniform, other joints 0)."""
    robot = reference.robot
    q = _configurations(600, seed=1)
    d = reference.evaluate(q, jacobians=False).distances
    for k, (a, b) in enumerate(CAPSULE_PAIRS):
        hit = _collides(robot, [a], [b], q)
        assert hit.sum() >= 5, (a, b, hit.sum())  # the sample does reach collisions
        assert np.all(d[hit, k] <= 0), (a, b, d[hit, k].max())
    qs = np.zeros((1500, 12))
    qs[:, :2] = np.random.default_rng(2).uniform(-np.pi, np.pi, (1500, 2))
    hit = _collides(robot, ["base_link"], ["FL_UPPER_LEG"], qs)
    ds = reference.evaluate(qs, jacobians=False).distances[:, 2]
    assert hit.sum() > 300 and (~hit).sum() > 300
    assert np.all(ds[hit] <= 0), ds[hit].max()


# ----------------------------------------------------------------------------- evaluate


def test_evaluate_json_matches_numpy_reference(built, reference, workdir):
    path, _ = built
    q = _configurations(40, seed=3)
    np.save(workdir / "q.npy", q)
    ref = reference.evaluate(q)
    assert (ref.distances[:, :2] < 0).any() and (ref.distances[:, 2] < 0).any()  # collisions included
    out, one = run_cli_together([
        ("evaluate", path, "--q-file", workdir / "q.npy", "--jacobian", "--json"),
        # one configuration on the command line, numpy backend
        ("evaluate", path, "--q", *q[7].tolist(), "--backend", "numpy", "--json"),
    ])
    assert out["pair_names"] == PAIR_NAMES and out["units"] == ["m", "m", "rad"]
    assert out["backend"] == "c"  # gcc is there: the default backend is the compiled C
    np.testing.assert_allclose(out["distances"], ref.distances, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["jacobians"], ref.jacobians, rtol=0, atol=1e-12)
    # the numpy backend in the command computes the very numbers of this process
    assert one["backend"] == "numpy" and "jacobians" not in one
    np.testing.assert_array_equal(one["distances"], reference.evaluate(q[7], jacobians=False).distances)


# ----------------------------------------------------------------------------- codegen

HARNESS = r"""
#include <stdio.h>
#include "tiny_solo.h"

int main(void)
{
    double q[TINY_SOLO_NQ], v[TINY_SOLO_NQ], tau[TINY_SOLO_NQ];
    double d[TINY_SOLO_NPAIRS], J[TINY_SOLO_NPAIRS * TINY_SOLO_NQ];
    int i, rc = 0;
    while (1) {
        for (i = 0; i < TINY_SOLO_NQ; ++i) if (scanf("%lf", &q[i]) != 1) return rc;
        for (i = 0; i < TINY_SOLO_NQ; ++i) if (scanf("%lf", &v[i]) != 1) return 3;
        rc |= tiny_solo_distances(q, d, J);
        rc |= tiny_solo_safety_torque(q, v, tau);
        for (i = 0; i < TINY_SOLO_NPAIRS; ++i) printf("%.17g ", d[i]);
        for (i = 0; i < TINY_SOLO_NPAIRS * TINY_SOLO_NQ; ++i) printf("%.17g ", J[i]);
        for (i = 0; i < TINY_SOLO_NQ; ++i) printf("%.17g ", tau[i]);
        printf("\n");
    }
}
"""


def test_codegen_compile_and_own_gcc_harness(built, reference, workdir):
    path, _ = built
    out_dir = workdir / "c"
    info = run_cli("codegen", path, "-o", out_dir, "--compile", "--json")
    c_path, h_path = Path(info["c"]), Path(info["h"])
    assert c_path.is_file() and h_path.is_file() and Path(info["library"]).is_file()
    assert (info["prefix"], info["nq"], info["n_pairs"], info["precision"]) == ("tiny_solo", 12, 3, "double")
    assert c_path.parent.resolve() == out_dir.resolve()
    gcc = shutil.which("gcc")
    assert gcc, "gcc is required"
    # the emitted C alone passes strict C89 and C99 compiles (our flags, not the library's)
    for std in ("-std=c89", "-std=c99"):
        res = subprocess.run([gcc, std, "-pedantic-errors", "-Wall", "-Wextra", "-Werror", "-c", str(c_path),
                              "-o", str(workdir / "tiny.o")], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    # a harness of ours, linked against the emitted sources, agrees with the numpy reference
    (workdir / "main.c").write_text(HARNESS)
    exe = workdir / "harness"
    res = subprocess.run([gcc, "-std=c89", "-pedantic-errors", "-Wall", "-Werror", "-O2", "-I", str(out_dir),
                          str(workdir / "main.c"), str(c_path), "-o", str(exe), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    q = _configurations(30, seed=4)
    v = np.random.default_rng(5).normal(scale=2.0, size=q.shape)
    stdin = "\n".join(" ".join(f"{x:.17g}" for x in np.r_[qi, vi]) for qi, vi in zip(q, v)) + "\n"
    res = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr  # 0: no input rejected
    rows = np.array([list(map(float, line.split())) for line in res.stdout.splitlines()])
    assert rows.shape == (30, 3 + 36 + 12)
    ref = reference.evaluate(q)
    np.testing.assert_allclose(rows[:, :3], ref.distances, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 3:39].reshape(30, 3, 12), ref.jacobians, rtol=0, atol=1e-12)
    parts = hc.SafetyController(reference).compute(q, v)
    assert parts.active.any(axis=1).sum() > 10  # the torque is not trivially zero
    np.testing.assert_allclose(rows[:, 39:], parts.torque, rtol=0, atol=1e-10)


# ----------------------------------------------------------------------------- simulate


def test_simulate_json_with_and_without_safety(built, reference):
    """The shoulder motion brings the FL upper leg towards the base: with the safety layer the
    learned pair gets active and its closest model distance stays larger than without."""
    path, _ = built
    duration, dt = 0.5, 1e-3
    argv = ("simulate", path, "--motion", "shoulder", "--duration", duration, "--json")
    results = run_cli_together([argv, (*argv, "--no-safety")])
    on, off = results
    for out, safety in ((on, True), (off, False)):
        assert out["motion"] == "shoulder" and out["safety"] is safety and out["dt"] == dt
        assert out["steps"] == round(duration / dt) + 1  # the documented count, initial state included
        assert set(out["min_model_distance"]) == set(PAIR_NAMES)
        assert 0 <= out["collision_steps"] <= out["steps"]
        assert out["min_mesh_distance"] >= 0
    assert off["max_safety_torque"] == 0 and not off["active_steps"]
    assert 0 < on["max_safety_torque"] <= reference.torque_limit + 1e-12
    assert on["active_steps"].get(LEARNED, 0) > 0
    d0 = reference.gains.d0[2]
    assert off["min_model_distance"][LEARNED] < d0  # without safety the leg goes deep into the zone
    assert on["min_model_distance"][LEARNED] > off["min_model_distance"][LEARNED] + 0.02
    # the hind legs do not move in this motion: the same distance with or without safety
    hind = PAIR_NAMES[1]
    assert on["min_model_distance"][hind] == pytest.approx(off["min_model_distance"][hind], abs=1e-9)


# ----------------------------------------------------------------------------- bench


def test_bench_json(built, reference, workdir):
    path, _ = built
    out_dir = workdir / "bench"
    out = run_cli("bench", path, "--out-dir", out_dir, "--json")
    robot = reference.robot
    assert out["model"] == "tiny_solo" and out["backend"] == "c" and out["precision"] == "double"
    assert (out["pairs"], out["capsule_pairs"], out["learned_pairs"], out["nq"]) == (3, 2, 1, 12)
    groups = [([a], [b]) for a, b in CAPSULE_PAIRS] + [(["base_link"], ["FL_UPPER_LEG"])]
    n_geometry_pairs = sum(len([g for x in a for g in robot.body_geometry_ids(x)])
                           * len([g for x in b for g in robot.body_geometry_ids(x)]) for a, b in groups)
    assert out["coal_geometry_pairs"] == n_geometry_pairs == 9  # lower legs carry a foot mesh each
    timings = [k for k in out if k.endswith("_us") and not isinstance(out[k], list)]
    assert {"python_us", "peer_us", "numpy_us", "c_us", "c_torque_us", "coal_mesh_us"} <= set(timings)
    for key in timings:
        assert np.isfinite(out[key]) and out[key] > 0, key
    assert out["python_batch_configs_per_s"] == pytest.approx(1e6 / out["python_batch_us"], rel=1e-9)
    assert out["python_vs_peer"] == pytest.approx(out["python_us"] / out["peer_us"], rel=1e-9)
    assert out["c_min_us"] == min(out["c_runs_us"]) and out["c_us"] == pytest.approx(np.median(out["c_runs_us"]))
    # the C it timed is in --out-dir: its line count, and it computes the reference's numbers
    (c_file,) = out_dir.glob("*.c")
    assert out["c_lines"] == len(c_file.read_text().splitlines())
    assert all(out["operations"][k] > 0 for k in ("distances", "distances_only", "safety_torque"))
    assert out["operations"]["distances_only"] < out["operations"]["distances"]
    from hybrid_collision.codegen.model_codegen import load_compiled

    timed = load_compiled(out_dir)
    q = _configurations(20, seed=6)
    np.testing.assert_allclose(timed.evaluate(q).distances, reference.evaluate(q).distances, rtol=0, atol=1e-12)
