"""The thin CPython extension ``_hc_fastcall`` (``fastcall.c``): single-configuration calls into a
compiled model without ctypes' per-call argument conversion.

It is compiled once per Python, numpy and source version into the kernel cache
(:mod:`~hybrid_collision.codegen.kernel_cache`) and imported from there. Where it cannot be built
(no Python headers, no compiler), :func:`load_fastcall` says why and the compiled model falls back to
ctypes for single calls.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import sys
import sysconfig
import threading
from pathlib import Path
from types import ModuleType

import numpy as np

from hybrid_collision.codegen.build import CompileError, find_compiler, run_compiler
from hybrid_collision.codegen.kernel_cache import build_once, cache_root

_SOURCE = Path(__file__).with_name("fastcall.c")
_MODULE = "_hc_fastcall"
_lock = threading.Lock()
_loaded: dict[str, ModuleType | str] = {}  # folder → module, or the reason it could not be built


def _suffix() -> str:
    return sysconfig.get_config_var("EXT_SUFFIX") or importlib.machinery.EXTENSION_SUFFIXES[0]


def _key(compiler: str) -> str:
    h = hashlib.sha256()
    for part in (_SOURCE.read_bytes(), sys.version.encode(), np.__version__.encode(), compiler.encode(),
                 _suffix().encode()):
        h.update(part)
        h.update(b"\0")
    return h.hexdigest()[:20]


def _build(folder: Path, compiler: str) -> None:
    include = sysconfig.get_paths().get("include", "")
    if not (Path(include) / "Python.h").is_file():
        raise CompileError(f"no Python.h in {include!r}: install the Python development headers (e.g. python3-dev)")
    target = folder / f"{_MODULE}{_suffix()}"
    cmd = [compiler, "-O2", "-fPIC", "-shared", "-Wall", f"-I{include}", f"-I{np.get_include()}",
           str(_SOURCE), "-o", str(target)]
    run_compiler(cmd, "compiling the fast-call extension", timeout=300.0)


def _valid(folder: Path) -> bool:
    return (folder / f"{_MODULE}{_suffix()}").is_file()


def load_fastcall(cache_dir=None, cc: str | None = None) -> ModuleType | str:
    """The imported ``_hc_fastcall`` module, or the reason (a string) it is not available."""
    try:
        compiler = find_compiler(cc)
    except CompileError as exc:
        return str(exc)
    folder = cache_root(cache_dir) / "fastcall" / _key(compiler)
    with _lock:
        if str(folder) in _loaded:
            return _loaded[str(folder)]
        try:
            build_once(folder, lambda tmp: _build(tmp, compiler), _valid)
            spec = importlib.util.spec_from_file_location(_MODULE, folder / f"{_MODULE}{_suffix()}")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            result: ModuleType | str = module
        except (CompileError, OSError, ImportError) as exc:
            result = f"the fast-call extension could not be built or loaded: {exc}"
        _loaded[str(folder)] = result
        return result
