"""Generated C for the Solo12 feet: forward kinematics + Jacobians, timed from C.

    .venv/bin/python benchmarks/bench_codegen_fk.py [--json]

Two functions, each generated, compiled (-O3 with the strict C89 flags) and called in a loop
from a small generated C harness (not through ctypes, whose ~1 µs call overhead would swamp the
code): "feet" = the 4 foot positions (12) and their translational Jacobians (12 × 12); "frames"
= the 4 feet's full placements (R, p) and 6 × 12 LOCAL_WORLD_ALIGNED Jacobians. Prints code
generation / compile times, instruction counts and µs per call, with Pinocchio (Python) for
reference.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

import hybrid_collision as hc  # noqa: E402
from _common import machine, median_seconds  # noqa: E402
from hybrid_collision.codegen import SymbolicKinematics, compile_c, emit_c, time_c  # noqa: E402
from hybrid_collision.codegen.loader import CompiledModel  # noqa: E402

FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]


def build_functions(model):
    kin = SymbolicKinematics(model)
    pos = ca.vertcat(*[kin.frame_placement(f)[1] for f in FEET])
    jac = ca.vertcat(*[kin.frame_jacobian_world_aligned(f)[0:3, :] for f in FEET])
    feet = ca.Function("feet", [kin.q], [pos, jac], ["q"], ["d", "J"])
    rot = ca.vertcat(*[kin.frame_placement(f)[0] for f in FEET])
    jac6 = ca.vertcat(*[kin.frame_jacobian_world_aligned(f) for f in FEET])
    frames = ca.Function("frames", [kin.q], [rot, pos, jac6], ["q"], ["R", "p", "J6"])
    return feet, frames


def pinocchio_us(model, q) -> float:
    data = model.createData()
    ids = [model.getFrameId(f) for f in FEET]

    def run():
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i in ids:
            pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)

    return median_seconds(run, number=2000) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    model = hc.load_robot("solo12").model
    t0 = time.perf_counter()
    feet, frames = build_functions(model)
    t_symbolic = time.perf_counter() - t0
    pair_names = [f"{f}.{ax}" for f in FEET for ax in "xyz"]
    result = {"machine": machine()}
    with tempfile.TemporaryDirectory(prefix="bench_codegen_") as tmp:
        t0 = time.perf_counter()
        code = emit_c("solo12_feet", {"distances": feet, "frames": frames}, pair_names, 12, tmp)
        t_emit = time.perf_counter() - t0
        build = compile_c(code.c_path, tmp)
        lib = CompiledModel(build.library, code)
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, 12)
        ref_p, ref_j = (np.array(x) for x in feet(q))
        d, J = lib.evaluate(q)
        assert np.abs(d - ref_p.ravel()).max() < 1e-12 and np.abs(J - ref_j).max() < 1e-12
        t_feet = time_c(code, "distances")
        t_frames = time_c(code, "frames")
        ctypes_us = median_seconds(lambda: lib.evaluate(q), number=2000) * 1e6
        result.update(
            symbolic_s=t_symbolic,
            emit_s=t_emit,
            compile_s=build.seconds,
            compile_command=" ".join(build.command),
            feet_instructions=code.function("distances").n_instructions,
            feet_operations=code.function("distances").n_operations,
            frames_instructions=code.function("frames").n_instructions,
            frames_operations=code.function("frames").n_operations,
            feet_c_us=t_feet.us_per_call,
            feet_c_batch_us=t_feet.us_per_call_batch,
            frames_c_us=t_frames.us_per_call,
            frames_c_batch_us=t_frames.us_per_call_batch,
            feet_ctypes_single_us=ctypes_us,
            pinocchio_python_us=pinocchio_us(model, q),
        )
    if args.json:
        print(json.dumps(result))
        return
    r = result
    print(f"machine: {r['machine']}")
    print(f"symbolic kinematics {r['symbolic_s'] * 1e3:.0f} ms, emit {r['emit_s'] * 1e3:.0f} ms, "
          f"compile {r['compile_s']:.2f} s ({r['compile_command'].split(' -o ')[0]})")
    print(f"feet   p (12) + J (12x12):          {r['feet_operations']:5d} operations "
          f"({r['feet_instructions']} instructions)  C {r['feet_c_us']:.3f} µs/call, "
          f"batched {r['feet_c_batch_us']:.3f} µs/config")
    print(f"frames R, p + J6 (4 x 6x12):        {r['frames_operations']:5d} operations "
          f"({r['frames_instructions']} instructions)  C {r['frames_c_us']:.3f} µs/call, "
          f"batched {r['frames_c_batch_us']:.3f} µs/config")
    print(f"same feet through ctypes (1 config): {r['feet_ctypes_single_us']:.2f} µs/call; "
          f"Pinocchio from Python (FK + 4 frame Jacobians): {r['pinocchio_python_us']:.2f} µs")


if __name__ == "__main__":
    main()
