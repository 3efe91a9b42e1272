"""ANSI C of a whole :class:`~hybrid_collision.model.HybridCollisionModel` (paper §IV-B, DESIGN §8):
generate, compile, load, reload.

>>> lib = generate_c(model, "build/solo12")          # solo12.c, solo12.h, solo12.json, libsolo12_<hash>.so
>>> out = lib.evaluate(q)                            # CollisionResult, like model.evaluate(q)
>>> tau = lib.torque(q, v)                           # == SafetyController(model).torque(q, v)
>>> lib = load_compiled("build/solo12")              # later, without the model
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from hybrid_collision.codegen.build import OPT_FLAGS, compile_c
from hybrid_collision.codegen.emit import PRECISIONS, GeneratedCode, emit_c
from hybrid_collision.codegen.loader import CompiledModel
from hybrid_collision.codegen.model_function import ModelFunctions, build_model_functions
from hybrid_collision.errors import ConfigError, InputError, ModelFileError
from hybrid_collision.result import CollisionResult
from hybrid_collision.validation import as_finite_array

#: Key of the model description inside the C build's JSON sidecar.
MODEL_INFO_KEY = "hybrid_model"
MODEL_INFO_VERSION = 1


class CompiledCollisionModel(CompiledModel):
    """The compiled C of a hybrid collision model, called through ctypes.

    ``evaluate(q)`` returns the same :class:`CollisionResult` as the model's own ``evaluate``
    (pair names, units), ``torque(q, v)`` the saturated safety torque of eq. 9–10. Both take
    batches ``(..., n)`` (a floating-base ``q`` of the robot's full size is accepted, its base
    part dropped) and run them in the C ``_batch`` loop: one ctypes call per batch.
    """

    def __init__(self, library, code) -> None:
        super().__init__(library, code)
        info = self.code.info.get(MODEL_INFO_KEY)
        if not isinstance(info, dict) or info.get("version") != MODEL_INFO_VERSION:
            raise ModelFileError(
                f"{str(self.code.meta_path)!r} does not describe a hybrid collision model (no "
                f"{MODEL_INFO_KEY!r} entry of version {MODEL_INFO_VERSION}); regenerate with generate_c(model, ...)"
            )
        self.units = [str(u) for u in info["units"]]
        self.full_nq = int(info.get("full_nq", self.nq))
        self.joint_names = [str(j) for j in info.get("joint_names", [])]
        self.generation = dict(info)
        if len(self.units) != self.n_pairs:
            raise ModelFileError("units and pair names of the C build description disagree; regenerate")

    @property
    def name(self) -> str:
        return self.code.name

    def _q(self, q) -> np.ndarray:
        allowed = (self.nq,) if self.full_nq == self.nq else (self.nq, self.full_nq)
        try:
            arr = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"q must be a numeric array, got {type(q).__name__}: {exc}") from None
        if arr.ndim == 0 or arr.shape[-1] not in allowed:
            want = " or ".join(str(a) for a in allowed)
            raise InputError(f"q must have shape (..., {want}), got {arr.shape}; pass one configuration per row")
        if arr.shape[-1] != self.nq:
            as_finite_array(arr[..., : self.full_nq - self.nq], "q (floating-base part)")
            arr = arr[..., self.full_nq - self.nq :]
        return arr

    def evaluate(self, q, jacobians: bool = True) -> CollisionResult:
        """Distances (..., P) and Jacobians (..., P, n) at ``q`` from the compiled code;
        ``jacobians=False`` returns zero Jacobians, as the Python model does."""
        (d, jac), _ = self.call("distances", self._q(q))
        if not jacobians:
            jac = np.zeros_like(jac)
        return CollisionResult(distances=d, jacobians=jac, pair_names=list(self.pair_names), units=list(self.units))

    def torque(self, q, v) -> np.ndarray:
        """Saturated safety torque (..., n) at (q, v) (eq. 9–10), from ``<p>_safety_torque``."""
        return super().torque(self._q(q), v)

    def __repr__(self) -> str:
        return (f"CompiledCollisionModel({self.name!r}: prefix {self.prefix!r}, {self.n_pairs} pairs, n={self.nq}, "
                f"{self.code.precision}, library {self.library_path.name!r})")


def _model_info(model, functions: ModelFunctions, seconds: float) -> dict:
    robot = model.robot
    return {
        "version": MODEL_INFO_VERSION,
        "units": list(functions.units),
        "full_nq": int(getattr(robot, "full_nq", model.nq)),
        "joint_names": [str(j) for j in getattr(model, "joint_names", [])],
        "n_capsule_pairs": len(model.capsule_pairs),
        "n_learned_pairs": len(model.learned_pairs),
        "torque_limit": None if model.torque_limit is None else np.asarray(model.torque_limit, float).tolist(),
        "d0": np.asarray(model.gains.d0, float).tolist(),
        "ke": np.asarray(model.gains.ke, float).tolist(),
        "kv": np.asarray(model.gains.kv, float).tolist(),
        "jacobian_nnz": int(functions.info.get("jacobian_nnz", 0)),
        "symbolic_seconds": float(seconds),
    }


def _command(build) -> list[str]:
    """The compiler command with the library's final name (it is written to a temporary name)."""
    cmd = list(build.command)
    if "-o" in cmd:
        cmd[cmd.index("-o") + 1] = str(build.library)
    return cmd


def _write_description(code: GeneratedCode) -> None:
    code.meta_path.write_text(json.dumps(code.to_json(), indent=1), encoding="utf-8")


def generate_c(
    model,
    out_dir,
    precision: str = "double",
    compile: bool = True,
    *,
    name: str | None = None,
    cc: str | None = None,
    opt_flags: tuple[str, ...] = OPT_FLAGS,
    extra_flags: tuple[str, ...] = (),
    fast_tanh: bool = True,
) -> CompiledCollisionModel | GeneratedCode:
    """Write ``<prefix>.c`` and ``<prefix>.h`` (DESIGN §8: ``<p>_distances``, ``<p>_safety_torque``,
    their ``_batch`` loops, sizes, pair-name table) of ``model`` into ``out_dir``, plus the JSON
    description the loader reads; with ``compile`` also build ``lib<prefix>_<hash>.so`` (strict
    C89 flags enforced) and return the loaded :class:`CompiledCollisionModel`, else the
    :class:`GeneratedCode` description. ``name`` overrides the model name (the C prefix is its
    sanitised form). Timings: ``.generation["symbolic_seconds"]``, ``["emit_seconds"]``,
    ``["compile_seconds"]`` of the returned object (``.info[...]`` of a GeneratedCode); an
    identical library already in ``out_dir`` is reused (``["compile_reused"]``, 0 s)."""
    if precision not in PRECISIONS:
        raise ConfigError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    start = time.perf_counter()
    functions = build_model_functions(model)
    symbolic = time.perf_counter() - start
    info = _model_info(model, functions, symbolic)
    start = time.perf_counter()
    code = emit_c(
        name if name is not None else model.name, functions.as_dict(), functions.pair_names, functions.nq,
        out_dir, precision, fast_tanh=fast_tanh, info={MODEL_INFO_KEY: info},
        joint_names=info["joint_names"] or None,
    )
    info["emit_seconds"] = time.perf_counter() - start
    if not compile:
        code = dataclasses.replace(code, info={MODEL_INFO_KEY: info})
        _write_description(code)
        return code
    build = compile_c(code.c_path, out_dir, cc=cc, opt_flags=opt_flags, extra_flags=extra_flags, strict=True)
    info.update(
        library=build.library.name,
        compile_seconds=build.seconds,
        compile_reused=build.seconds == 0.0,  # an identical library was already in out_dir
        compile_command=_command(build),
    )
    code = dataclasses.replace(code, info={MODEL_INFO_KEY: info})
    _write_description(code)
    return CompiledCollisionModel(build.library, code)


def _sources_digest(code: GeneratedCode) -> str:
    try:
        header = code.h_path.read_bytes()
        source = code.c_path.read_bytes()
    except OSError as exc:
        raise ModelFileError(f"cannot read the generated sources: {exc}") from None
    return hashlib.sha256(header + source).hexdigest()


def load_compiled(path, *, compile_missing: bool = True, cc: str | None = None) -> CompiledCollisionModel:
    """Reload a model built by :func:`generate_c`: ``path`` is its output folder (holding one
    build description ``<prefix>.json``) or the ``.json`` itself. The sources must be the ones
    generated (SHA-256 checked); a missing library is compiled again when ``compile_missing``."""
    path = Path(path)
    if path.is_dir():
        metas = []
        for candidate in sorted(path.glob("*.json")):
            try:
                text = json.loads(candidate.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(text, dict) and text.get("format") == "hybrid-collision-c":
                metas.append(candidate)
        if not metas:
            raise ModelFileError(f"no generated C model in {str(path)!r}: run generate_c(model, {str(path)!r}) first")
        if len(metas) > 1:
            raise ModelFileError(
                f"{str(path)!r} holds several C builds ({', '.join(m.name for m in metas)}): pass the .json of one"
            )
        path = metas[0]
    if not path.is_file():
        raise ModelFileError(f"C build description {str(path)!r} not found")
    code = GeneratedCode.from_json(path)
    if code.source_sha256 and _sources_digest(code) != code.source_sha256:
        raise ModelFileError(
            f"{code.c_path.name} / {code.h_path.name} differ from what was generated (checksum): regenerate them"
        )
    info = code.info.get(MODEL_INFO_KEY, {})
    library = code.c_path.parent / str(info.get("library", ""))
    if not info.get("library") or not library.is_file():
        if not compile_missing:
            raise ModelFileError(f"no compiled library for {code.c_path.name}: compile it or pass compile_missing=True")
        build = compile_c(code.c_path, code.c_path.parent, cc=cc, strict=True)
        library = build.library
        info = dict(info, library=library.name, compile_seconds=build.seconds, compile_command=_command(build))
        code = dataclasses.replace(code, info={**code.info, MODEL_INFO_KEY: info})
        _write_description(code)
    return CompiledCollisionModel(library, code)
