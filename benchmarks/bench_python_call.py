"""Where a single-configuration call from Python spends its time: the same compiled ``<p>_distances``
reached through the package's loader (ctypes, general path), bare ctypes with prebound pointers,
cffi (ABI mode, if installed), and the fast-call extension — plus the backends' own ``evaluate``
and the Pinocchio + coal capsule peer, in one run over the same varied configurations.

    python benchmarks/bench_python_call.py [--model solo12] [--number 20000] [--json]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine  # noqa: E402

import hybrid_collision as hc  # noqa: E402
from hybrid_collision.codegen.bench import interleaved_medians  # noqa: E402
from hybrid_collision.codegen.peer import CapsulePeer  # noqa: E402


def call_mechanisms(model, configs: list[np.ndarray], number: int, repeat: int) -> dict[str, float]:
    lib = model.set_backend("c").evaluator
    d, jac = np.empty(len(model.pair_names)), np.empty((len(model.pair_names), model.nq))
    raw = lib.symbol("distances")
    raw.restype, raw.argtypes = ctypes.c_int, [ctypes.c_void_p] * 3
    buffer = np.empty(model.nq)
    pointers = buffer.ctypes.data, d.ctypes.data, jac.ctypes.data

    def bare_ctypes(q):
        buffer[:] = q
        raw(*pointers)
        return d.copy(), jac.copy()

    fns = {
        "loader_ctypes_general_path": lambda q: lib._evaluate(q, True, None),
        "bare_ctypes_prebound_copy": bare_ctypes,
        "fastcall_extension_result": lib.kernel.evaluate,
        "fastcall_extension_into": lambda q: lib.kernel.evaluate_into(q, d, jac),
        "model_evaluate_c": model.evaluate,
        "peer_pin_coal_capsules": CapsulePeer(model).compute,
    }
    try:
        import cffi

        ffi = cffi.FFI()
        ffi.cdef(f"int {lib.prefix}_distances(const double *q, double *d, double *J);")
        clib = ffi.dlopen(str(lib.library_path))
        cfn = getattr(clib, f"{lib.prefix}_distances")

        def cffi_call(q):
            d_, j_ = np.empty_like(d), np.empty_like(jac)
            cfn(ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", d_), ffi.from_buffer("double[]", j_))
            return d_, j_

        fns["cffi_abi_from_buffer"] = cffi_call
    except ImportError:
        pass
    return interleaved_medians(fns, configs, repeat, number)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="solo12")
    parser.add_argument("--number", type=int, default=20000, help="calls per round")
    parser.add_argument("--repeat", type=int, default=9, help="rounds (medians reported)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    model = hc.load_model(args.model)
    rng = np.random.default_rng(0)
    configs = [np.array(q) for q in rng.uniform(-np.pi, np.pi, (256, model.nq))]
    times = call_mechanisms(model, configs, args.number, args.repeat)
    times["casadi_evaluate"] = interleaved_medians(
        {"c": hc.load_model(args.model, backend="casadi").evaluate}, configs, 3, 500)["c"]
    if args.json:
        print(json.dumps({"machine": machine(), "us_per_call": times}, indent=1))
        return 0
    print(f"machine: {machine()}; model {args.model}, d + J, µs per call (median of {args.repeat} rounds)")
    for key, value in times.items():
        print(f"  {key:<32s} {value:9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
