"""One call from CasADi functions to C sources, a compiled library and its Python loader."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import casadi as ca

from hybrid_collision.codegen.build import OPT_FLAGS, compile_c
from hybrid_collision.codegen.emit import GeneratedCode, emit_c
from hybrid_collision.codegen.loader import CompiledModel


def generate_c(
    name: str,
    functions: Mapping[str, ca.Function],
    pair_names: Sequence[str],
    nq: int,
    out_dir: str | Path,
    precision: str = "double",
    compile: bool = True,
    *,
    cse: bool = True,
    cc: str | None = None,
    opt_flags: tuple[str, ...] = OPT_FLAGS,
    extra_flags: tuple[str, ...] = (),
) -> CompiledModel | GeneratedCode:
    """Emit ``<prefix>.c`` / ``<prefix>.h`` for ``functions`` (see :func:`emit_c`: ``"distances"``
    q → (d, J) required, ``"safety_torque"`` (q, v) → tau) into ``out_dir``; with ``compile``
    build them (strict C89 flags enforced) and return the loaded :class:`CompiledModel`, else
    the :class:`GeneratedCode` description."""
    code = emit_c(name, functions, pair_names, nq, out_dir, precision, cse=cse)
    if not compile:
        return code
    build = compile_c(code.c_path, out_dir, cc=cc, opt_flags=opt_flags, extra_flags=extra_flags, strict=True)
    return CompiledModel(build.library, code)
