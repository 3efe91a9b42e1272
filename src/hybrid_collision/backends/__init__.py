"""Where a model's distances, Jacobians and safety torque are computed.

``"c"``: the model's generated C, compiled once into the kernel cache and called directly (the
default where a C compiler works); ``"casadi"``: the same graph evaluated by CasADi (no compiler);
``"numpy"``: the reference implementation. All agree to 1e-12. ``"auto"`` (the default, or
``$HYBRID_COLLISION_BACKEND``) takes ``"c"`` and falls back to ``"casadi"`` with one warning naming
why the C could not be built.
"""

from __future__ import annotations

import os
import warnings

from hybrid_collision.errors import InputError

BACKENDS = ("c", "casadi", "numpy")
#: Environment variable choosing the backend of models that do not name one.
BACKEND_ENV = "HYBRID_COLLISION_BACKEND"


class BackendWarning(UserWarning):
    """The C backend could not be built; the model runs on a slower one."""


def checked_backend(name) -> str:
    """``name`` if it is ``"auto"`` or one of :data:`BACKENDS`; ``None`` → ``$HYBRID_COLLISION_BACKEND``
    or ``"auto"``."""
    if name is None:
        name = os.environ.get(BACKEND_ENV) or "auto"
        where = f"${BACKEND_ENV}"
    else:
        where = "backend"
    if name != "auto" and name not in BACKENDS:
        raise InputError(f"{where} must be 'auto' or one of {', '.join(map(repr, BACKENDS))}, got {name!r}")
    return name


def make_backend(model, name: str, *, cache_dir=None, threads: int | None = None):
    """The evaluator of ``model`` for backend ``name`` (checked by :func:`checked_backend`)."""
    from hybrid_collision.codegen.build import CompileError

    if name == "numpy":
        from hybrid_collision.backends.numpy_backend import NumpyBackend

        return NumpyBackend(model)
    if name == "casadi":
        from hybrid_collision.backends.casadi_backend import CasadiBackend

        return CasadiBackend(model)
    from hybrid_collision.codegen.kernel_cache import cached_compiled_model

    try:
        compiled = cached_compiled_model(model, cache_dir=cache_dir, threads=threads)
    except CompileError as exc:
        if name == "c":
            raise
        warnings.warn(f"hybrid-collision: model {model.name!r} runs on the 'casadi' backend, not 'c': {exc}",
                      BackendWarning, stacklevel=4)
        return make_backend(model, "casadi")
    if compiled.fastcall_unavailable:
        warnings.warn(f"hybrid-collision: single-configuration calls of model {model.name!r} go through ctypes "
                      f"(about 10 µs more per call): {compiled.fastcall_unavailable}", BackendWarning, stacklevel=4)
    return compiled
