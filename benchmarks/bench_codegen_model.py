"""Generated C of the full Solo12 hybrid model, timed from C, against Python and coal (issue 6 targets).

    .venv/bin/python benchmarks/bench_codegen_model.py [--json] [--quick] [--variants]

Models: Solo12's 20 fitted capsule pairs + 4 shoulder networks, once with 2-D [4,8,1] networks
(base vs upper leg in HAA, HFE) and once with 3-D [6,48,18,1] networks (base vs upper + lower leg
in HAA, HFE, KFE). The networks are trained briefly on a small real joint-space dataset of the FL
shoulder and mirrored onto the other legs (the weights do not change the cost). For each model,
:func:`hybrid_collision.codegen.bench.bench_model` reports, in one run: Python ``evaluate``
(single q and batched), the C ``<p>_distances`` and ``<p>_safety_torque`` (single calls and the
``_batch`` loop, timed by a C harness), coal's exact mesh distances of the same pairs, the
generation and compile times, and callgrind instruction counts (repeatable on a shared machine).
``--variants`` adds the same 2-D model built with libm's ``tanh``, with ``-march=x86-64-v3`` (AVX2 +
FMA) and with ``-march=native`` (valgrind cannot count AVX-512 code).

Targets (issue 6): 2-D model d + J ≤ 1.2 µs/call; 3-D ≤ 8 µs; safety torque adds ≤ 0.2 µs;
code generation + compile of Solo12 ≤ 30 s.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time

import numpy as np

import hybrid_collision as hc
from hybrid_collision.approximators.mlp import MLPApproximator
from hybrid_collision.build import assemble_model, build_capsule_model
from hybrid_collision.codegen.bench import bench_model
from hybrid_collision.codegen.build import CompileError
from hybrid_collision.codegen.model_codegen import generate_c
from hybrid_collision.codegen.timing import count_instructions, time_c
from hybrid_collision.jointspace.dataset import sample_dataset
from hybrid_collision.jointspace.presets import solo12_shoulder
from hybrid_collision.model import LearnedPair

SIGNS = {"FL": [1, 1, 1], "FR": [-1, 1, 1], "HL": [1, -1, -1], "HR": [-1, -1, -1]}
TARGETS = {"solo12_2d": 1.2, "solo12_3d": 8.0}


def solo12_model(robot, dims: int, hidden: tuple[int, ...], seed: int = 0):
    """Solo12 capsule pairs + one trained shoulder network per leg (mirrored from FL)."""
    config = hc.load_config("solo12" if dims == 2 else "solo12_3d")
    base = build_capsule_model(config, robot)
    ds = sample_dataset(solo12_shoulder(robot, "FL", dims=dims), 2000, 300, seed=seed, progress=False)
    approx = MLPApproximator(hidden, box=ds.meta["box"], periodic=ds.meta["periodic"], max_iter=300, seed=seed)
    approx.fit(ds.q, ds.d)
    learned = []
    for pair in config.joint_space_pairs:
        leg = pair.name.split(":")[1][:2]
        learned.append(LearnedPair(pair.name, pair.joints, np.array([robot.joint_index(j) for j in pair.joints]),
                                   np.array(SIGNS[leg][:dims], dtype=float), approx, config.joint_space_pairs[0].name))
    return assemble_model(config, robot, base.capsules, learned)


def variant(model, label: str, seconds: float, repeats: int, **kwargs) -> dict:
    """The same model generated with other options: C time and instruction count only."""
    with tempfile.TemporaryDirectory(prefix="bench_variant_") as tmp:
        lib = generate_c(model, tmp, **kwargs)
        samples = [np.random.default_rng(0).uniform(-np.pi, np.pi, (64, model.nq))]
        flags = {"opt_flags": kwargs.get("opt_flags", ("-O3",)), "extra_flags": kwargs.get("extra_flags", ())}
        t = time_c(lib.code, "distances", samples=samples, seconds=seconds, repeats=repeats, **flags)
        try:
            n = count_instructions(lib.code, "distances", samples=samples, calls=500, **flags).instructions_per_call
        except CompileError:  # e.g. valgrind cannot run AVX-512 code
            n = None
        return {"variant": label, "c_us": t.us_per_call, "c_min_us": min(t.runs_us), "instructions": n}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="shorter timing runs")
    parser.add_argument("--variants", action="store_true", help="also libm tanh and -march=native builds")
    args = parser.parse_args()
    seconds, repeats = (0.05, 5) if args.quick else (0.3, 9)
    robot = hc.load_robot("solo12")
    results = {}
    models = {"solo12_2d": (2, (8,)), "solo12_3d": (3, (48, 18))}
    for key, (dims, hidden) in models.items():
        start = time.perf_counter()
        model = solo12_model(robot, dims, hidden)
        train = time.perf_counter() - start
        r = bench_model(model, seconds=seconds, repeats=repeats, coal_configs=3 if args.quick else 10)
        r["architecture"] = model.learned_pairs[0].approximator.architecture
        r["train_seconds"] = train
        r["torque_extra_us"] = r["c_torque_us"] - r["c_us"]
        r["torque_extra_min_us"] = r["c_torque_min_us"] - r["c_min_us"]
        r["target_us"] = TARGETS[key]
        if args.variants and key == "solo12_2d":
            r["variants"] = [
                variant(model, "libm tanh", seconds, repeats, fast_tanh=False),
                variant(model, "-O3 -march=x86-64-v3", seconds, repeats, extra_flags=("-march=x86-64-v3",)),
                variant(model, "-O3 -march=native", seconds, repeats, extra_flags=("-march=native",)),
            ]
        results[key] = r
    if args.json:
        print(json.dumps(results, indent=1))
        return
    print(f"machine: {results['solo12_2d']['machine']}")
    for key, r in results.items():
        gen = r["codegen_seconds"] + r["compile_seconds"]
        ok = r["c_us"] <= r["target_us"]
        print(f"\n{key}: {r['capsule_pairs']} capsule pairs + {r['learned_pairs']} x {r['architecture']} "
              f"({r['operations']['distances']} operations, {r['c_lines']} lines of C)")
        print(f"  C distances + Jacobians   {r['c_us']:8.3f} µs/call (min {r['c_min_us']:.3f}), batched "
              f"{r['c_batch_us']:.3f} µs/config   target ≤ {r['target_us']} µs: {'met' if ok else 'MISSED'}")
        print(f"  C safety torque           {r['c_torque_us']:8.3f} µs/call (min {r['c_torque_min_us']:.3f}), "
              f"{r['torque_extra_us']:+.3f} µs over distances (fastest runs {r['torque_extra_min_us']:+.3f}; "
              f"target ≤ +0.2)")
        if r["instructions"]:
            print(f"  callgrind instructions    {r['instructions']['distances']:8.0f} (distances), "
                  f"{r['instructions']['safety_torque']:.0f} (safety torque) per call")
        print(f"  Python evaluate           {r['python_us']:8.1f} µs (single q), {r['python_batch_us']:.1f} µs/config batched")
        print(f"  through ctypes (1 config) {r['ctypes_us']:8.1f} µs")
        print(f"  coal exact meshes         {r['coal_mesh_us']:8.0f} µs/config ({r['coal_geometry_pairs']} geometry pairs)")
        print(f"  code generation {r['codegen_seconds']:.2f} s + compile {r['compile_seconds']:.2f} s = {gen:.1f} s "
              f"(target ≤ 30 s)")
        for v in r.get("variants", []):
            count = "n/a" if v["instructions"] is None else f"{v['instructions']:.0f}"
            print(f"  variant {v['variant']:20s} {v['c_us']:8.3f} µs/call (min {v['c_min_us']:.3f}), "
                  f"{count} instructions")


if __name__ == "__main__":
    sys.exit(main())
