"""Time generated C functions from C: a small generated harness calls ``<p>_<name>`` in a loop.

Timing through ctypes would measure the Python call overhead (~1 µs), not the code. The harness
is a separate translation unit linked against the model compiled with the same flags as the
shared library, so nothing is inlined into the timing loop; inputs cycle through a table of
sample configurations so no result can be hoisted out of the loop.
"""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid_collision.codegen.build import OPT_FLAGS, STRICT_FLAGS, CompileError, find_compiler, run_compiler
from hybrid_collision.codegen.emit import GeneratedCode


@dataclass(frozen=True)
class CTiming:
    """Per-call times (µs) of one generated function, median over ``repeats`` runs."""

    function: str
    us_per_call: float
    us_per_call_batch: float
    runs_us: tuple[float, ...]
    runs_batch_us: tuple[float, ...]
    calls_per_run: int
    machine: str


def machine_name() -> str:
    """CPU model and core count, for benchmark reports."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu} ({os.cpu_count()} cores), {platform.system()} {platform.release()}"


def _harness(code: GeneratedCode, name: str, samples: list[np.ndarray]) -> str:
    spec = code.function(name)
    p = code.prefix
    real = f"{p}_real"
    m = samples[0].shape[0]
    lines = [
        "#define _POSIX_C_SOURCE 199309L",
        "#include <stdio.h>", "#include <stdlib.h>", "#include <time.h>",
        f'#include "{code.h_path.name}"',
        "static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);"
        " return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }",
        f"#define M {m}",
    ]
    for a, x in zip(spec.inputs, samples):
        vals = ", ".join(repr(float(v)) for v in np.asarray(x, dtype=float).ravel())
        lines.append(f"static const {real} in_{a.name}[M * {a.size}] = {{{vals}}};")
    for a in spec.outputs:
        lines.append(f"static {real} out_{a.name}[M * {a.size}];")
    single_args = [f"in_{a.name} + (long)(i % M) * {a.size}" for a in spec.inputs]
    single_args += [f"out_{a.name} + (long)(i % M) * {a.size}" for a in spec.outputs]
    batch_args = [f"in_{a.name}" for a in spec.inputs] + [f"out_{a.name}" for a in spec.outputs]
    first_out = spec.outputs[0].name
    lines += [
        "int main(int argc, char **argv) {",
        "  long n = atol(argv[1]), i; int r, reps = atoi(argv[2]); double t0, t1; volatile double sink = 0;",
        "  for (r = 0; r < reps; ++r) {",
        "    t0 = now();",
        f"    for (i = 0; i < n; ++i) {{ {p}_{name}({', '.join(single_args)}); }}",
        "    t1 = now();",
        f"    sink += out_{first_out}[0];",
        '    printf("single %.6f\\n", (t1 - t0) / (double)n * 1e6);',
        "  }",
        "  for (r = 0; r < reps; ++r) {",
        "    t0 = now();",
        f"    for (i = 0; i < n / M; ++i) {{ {p}_{name}_batch(M, {', '.join(batch_args)}); }}",
        "    t1 = now();",
        f"    sink += out_{first_out}[0];",
        '    printf("batch %.6f\\n", (t1 - t0) / (double)((n / M) * M) * 1e6);',
        "  }",
        "  return sink == 12345.678 ? 1 : 0;",
        "}",
    ]
    return "\n".join(lines) + "\n"


def time_c(
    code: GeneratedCode,
    name: str = "distances",
    *,
    samples: list[np.ndarray] | None = None,
    seconds: float = 0.2,
    repeats: int = 7,
    cc: str | None = None,
    opt_flags: tuple[str, ...] = OPT_FLAGS,
    extra_flags: tuple[str, ...] = (),
    seed: int = 0,
) -> CTiming:
    """Median µs per call of ``<p>_<name>`` (single calls and ``_batch``) measured in C.

    ``samples``: one (M, size) array per input (default: 64 configurations uniform in [−π, π]).
    Each run lasts about ``seconds``.
    """
    spec = code.function(name)
    if samples is None:
        rng = np.random.default_rng(seed)
        samples = [rng.uniform(-np.pi, np.pi, (64, a.size)) for a in spec.inputs]
    compiler = find_compiler(cc)
    with tempfile.TemporaryDirectory(prefix="hc_timing_") as tmp:
        tmp = Path(tmp)
        harness = tmp / "harness.c"
        harness.write_text(_harness(code, name, samples), encoding="ascii")
        obj = tmp / "model.o"
        inc = f"-I{code.c_path.parent}"
        run_compiler([compiler, *STRICT_FLAGS, *opt_flags, *extra_flags, inc, "-c", str(code.c_path), "-o", str(obj)],
             "compiling the model", 600)
        exe = tmp / "harness"
        run_compiler([compiler, "-O2", inc, str(harness), str(obj), "-o", str(exe), "-lm"], "compiling the harness", 600)

        def run(n: int, reps: int) -> tuple[list[float], list[float]]:
            try:
                out = subprocess.run([str(exe), str(n), str(reps)], capture_output=True, text=True,
                                     timeout=600, check=True).stdout
            except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
                raise CompileError(f"timing harness failed: {exc}") from None
            single = [float(s.split()[1]) for s in out.splitlines() if s.startswith("single")]
            batch = [float(s.split()[1]) for s in out.splitlines() if s.startswith("batch")]
            return single, batch

        probe, _ = run(2000, 1)
        n = max(int(seconds / max(probe[0], 1e-3) * 1e6), 1000)
        single, batch = run(n, repeats)
    return CTiming(
        function=name,
        us_per_call=float(np.median(single)),
        us_per_call_batch=float(np.median(batch)),
        runs_us=tuple(single),
        runs_batch_us=tuple(batch),
        calls_per_run=n,
        machine=machine_name(),
    )


@dataclass(frozen=True)
class InstructionCount:
    """Instructions executed per call of one generated function, counted by callgrind
    (repeatable on a shared machine, unlike wall-clock times)."""

    function: str
    instructions_per_call: float
    calls: int


def _count_harness(code: GeneratedCode, name: str, samples: list[np.ndarray]) -> str:
    spec = code.function(name)
    p = code.prefix
    real = f"{p}_real"
    m = samples[0].shape[0]
    lines = ["#include <stdlib.h>", f'#include "{code.h_path.name}"', f"#define M {m}"]
    for a, x in zip(spec.inputs, samples):
        vals = ", ".join(repr(float(v)) for v in np.asarray(x, dtype=float).ravel())
        lines.append(f"static const {real} in_{a.name}[M * {a.size}] = {{{vals}}};")
    for a in spec.outputs:
        lines.append(f"static {real} out_{a.name}[M * {a.size}];")
    args = [f"in_{a.name} + (long)(i % M) * {a.size}" for a in spec.inputs]
    args += [f"out_{a.name} + (long)(i % M) * {a.size}" for a in spec.outputs]
    lines += [
        "int main(int argc, char **argv) {",
        "  long n = atol(argv[1]), i; int bad = 0;",
        f"  for (i = 0; i < n; ++i) bad += {p}_{name}({', '.join(args)});",
        f"  return bad != 0 || out_{spec.outputs[0].name}[0] == 12345.678;",
        "}",
    ]
    return "\n".join(lines) + "\n"


def count_instructions(
    code: GeneratedCode,
    name: str = "distances",
    *,
    calls: int = 2000,
    samples: list[np.ndarray] | None = None,
    cc: str | None = None,
    opt_flags: tuple[str, ...] = OPT_FLAGS,
    extra_flags: tuple[str, ...] = (),
    seed: int = 0,
) -> InstructionCount:
    """Instructions per call of ``<p>_<name>`` (its whole call tree, libm included), counted
    with ``valgrind --tool=callgrind --toggle-collect=<p>_<name>`` over ``calls`` calls on
    sample inputs (default: 64 configurations uniform in [−π, π], seeded)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise CompileError("valgrind not found: install it (apt-get install valgrind) to count instructions")
    spec = code.function(name)
    if samples is None:
        rng = np.random.default_rng(seed)
        samples = [rng.uniform(-np.pi, np.pi, (64, a.size)) for a in spec.inputs]
    compiler = find_compiler(cc)
    symbol = f"{code.prefix}_{name}"
    with tempfile.TemporaryDirectory(prefix="hc_callgrind_") as tmp:
        tmp = Path(tmp)
        harness = tmp / "count.c"
        harness.write_text(_count_harness(code, name, samples), encoding="ascii")
        obj = tmp / "model.o"
        inc = f"-I{code.c_path.parent}"
        run_compiler([compiler, *STRICT_FLAGS, *opt_flags, *extra_flags, inc, "-c", str(code.c_path), "-o", str(obj)],
             "compiling the model", 600)
        exe = tmp / "count"
        run_compiler([compiler, "-O1", inc, str(harness), str(obj), "-o", str(exe), "-lm"], "compiling the harness", 600)
        out_file = tmp / "callgrind.out"
        cmd = [valgrind, "--tool=callgrind", f"--callgrind-out-file={out_file}", f"--toggle-collect={symbol}",
               str(exe), str(int(calls))]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, check=False)
        except subprocess.TimeoutExpired:
            raise CompileError(f"callgrind did not finish: {' '.join(cmd)}") from None
        text = out_file.read_text() if out_file.is_file() else ""
        found = re.search(r"^summary:\s+(\d+)", text, re.MULTILINE) or re.search(r"^totals:\s+(\d+)", text, re.MULTILINE)
        if proc.returncode != 0 or found is None:
            raise CompileError(f"callgrind failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return InstructionCount(function=name, instructions_per_call=int(found.group(1)) / calls, calls=int(calls))
