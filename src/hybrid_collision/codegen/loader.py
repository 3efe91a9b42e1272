"""Load a compiled model library with ``ctypes`` and call it on batched numpy arrays.

Every call goes through the C ``<p>_<name>_batch`` loop: one ctypes call per chunk of a batch, not
per configuration; ctypes releases the GIL during the call, so the chunks of a large batch run on
several threads.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hybrid_collision.batching import available_cores, run_chunks
from hybrid_collision.codegen.emit import FunctionSpec, GeneratedCode
from hybrid_collision.errors import InputError, ModelFileError
from hybrid_collision.validation import as_finite_array, as_real_array, checked_out, positive_int



class CompiledDistances(NamedTuple):
    """``distances`` (..., P) and ``jacobians`` (..., P, nq) from the compiled code."""

    distances: np.ndarray
    jacobians: np.ndarray


class CompiledModel:
    """A compiled hybrid-collision C library.

    >>> lib = CompiledModel(library_path, generated)      # generated: GeneratedCode
    >>> d, J = lib.evaluate(q)                              # q (..., nq)
    >>> tau = lib.torque(q, v)
    """

    def __init__(self, library: str | Path, code: GeneratedCode | str | Path, *, threads: int | None = None) -> None:
        self.threads = available_cores() if threads is None else positive_int(threads, "threads")
        self.code = code if isinstance(code, GeneratedCode) else GeneratedCode.from_json(code)
        self.library_path = Path(library)
        if not self.library_path.is_file():
            raise ModelFileError(f"compiled library not found: {str(self.library_path)!r}")
        try:
            self._dll = ctypes.CDLL(str(self.library_path.resolve()))
        except OSError as exc:
            raise ModelFileError(f"cannot load {str(self.library_path)!r}: {exc}") from None
        self.dtype = np.float32 if self.code.precision == "float" else np.float64
        self._batch = {}
        for spec in self.code.functions:
            try:
                fn = getattr(self._dll, f"{self.code.prefix}_{spec.name}_batch")
            except AttributeError:
                raise ModelFileError(
                    f"{str(self.library_path)!r} has no function {self.code.prefix}_{spec.name}_batch: "
                    "library and build description do not match; regenerate"
                ) from None
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * (len(spec.inputs) + len(spec.outputs))
            out_shapes = [_out_shape(spec, k) for k in range(len(spec.outputs))]
            self._batch[spec.name] = (spec, fn, out_shapes)
        self.pair_names = self._read_pair_names()

    # -- metadata ------------------------------------------------------------------------------
    @property
    def prefix(self) -> str:
        return self.code.prefix

    @property
    def nq(self) -> int:
        return self.code.nq

    @property
    def n_pairs(self) -> int:
        return len(self.code.pair_names)

    def symbol(self, name: str):
        """A raw ctypes function of the library, e.g. ``symbol("distances")`` → ``<p>_distances``."""
        return getattr(self._dll, f"{self.code.prefix}_{name}")

    @property
    def model_name(self) -> str:
        """The original model name, as stored in the library (``<p>_model_name``)."""
        start = ctypes.c_char.in_dll(self._dll, f"{self.code.prefix}_model_name")
        return ctypes.string_at(ctypes.addressof(start)).decode("utf-8", errors="replace")

    def _read_pair_names(self) -> tuple[str, ...]:
        table = (ctypes.c_char_p * self.n_pairs).in_dll(self._dll, f"{self.code.prefix}_pair_names")
        names = tuple(s.decode("utf-8") for s in table)
        if names != self.code.pair_names:
            raise ModelFileError("pair names of the library differ from its build description; regenerate")
        return names

    # -- calls -----------------------------------------------------------------------------------
    def has_function(self, name: str) -> bool:
        """Whether the library was generated with the function ``name`` (e.g. ``"distances_only"``)."""
        return name in self._batch

    def call(self, name: str, *inputs, check: bool = True, out: tuple[np.ndarray, ...] | None = None,
             threads: int | None = None) -> tuple[tuple[np.ndarray, ...], int]:
        """Evaluate the generated function ``name`` on batched inputs (..., rows[, cols]) (vectors:
        (..., size)). Returns the outputs (float64, batch shape + output shape; column vectors
        as (..., rows)) and the number of configurations the C code rejected as non-finite (their
        outputs are zero). The C code checks finiteness itself; with ``check`` (default) a rejected
        input raises :class:`InputError` naming it, with ``check=False`` its outputs are zero.

        The batch runs in chunks of :data:`~hybrid_collision.batching.CHUNK` configurations written
        straight into the outputs (memory: the outputs plus a chunk), on ``threads`` threads
        (default :attr:`threads`; the C calls release the GIL). ``out``: float64 arrays of the
        outputs' shapes to fill instead of new ones (double builds)."""
        try:
            spec, fn, out_shapes = self._batch[name]
        except KeyError:
            raise InputError(f"no generated function {name!r}; have {sorted(self._batch)}") from None
        if len(inputs) != len(spec.inputs):
            raise InputError(f"{name} takes {len(spec.inputs)} inputs ({[a.name for a in spec.inputs]})")
        arrays = [self._input(a, x) for a, x in zip(spec.inputs, inputs)]
        batch = arrays[0].shape[:-1]
        if len(arrays) > 1 and any(x.shape[:-1] != batch for x in arrays[1:]):
            try:
                batch = np.broadcast_shapes(*(x.shape[:-1] for x in arrays))
            except ValueError:
                shapes = ", ".join(f"{a.name} {x.shape}" for a, x in zip(spec.inputs, arrays))
                raise InputError(f"{name}: the inputs must have broadcastable batch shapes ({shapes})") from None
            arrays = [np.broadcast_to(x, batch + x.shape[-1:]) for x in arrays]
        n = math.prod(batch)
        # (n, size) views where the layout allows it; a chunk is converted / copied only when it must be
        flat = [x.reshape(n, x.shape[-1]) for x in arrays]
        outs = self._outputs(name, n, batch, out_shapes, out)

        def block(start: int, stop: int) -> int:
            with np.errstate(over="ignore", invalid="ignore"):  # float build: overflow -> inf -> rejected by C
                ins = [np.ascontiguousarray(x[start:stop], dtype=self.dtype) for x in flat]
            return int(fn(stop - start, *[a.ctypes.data for a in ins], *[o[start:stop].ctypes.data for o in outs]))

        bad = run_chunks(n, block, threads=self.threads if threads is None else threads)
        if bad and check:
            # the C code found a non-finite input: name it (InputError), else it overflowed float
            for a, x in zip(spec.inputs, arrays):
                as_finite_array(x, a.name, a.size)
            raise InputError(
                f"{name}: an input is outside the range of this float build (|x| > 3.4e38); "
                "use the double build"
            )
        if out is not None:
            return tuple(out), bad
        shaped = tuple(o.reshape(batch + o.shape[1:]) for o in outs)
        if self.dtype != np.float64:
            shaped = tuple(o.astype(np.float64) for o in shaped)
        return shaped, bad

    def _outputs(self, name, n, batch, out_shapes, out) -> list[np.ndarray]:
        """(n, ...) arrays the C code writes: new ones, or views of the caller's ``out``."""
        if out is None:
            return [np.empty((n,) + shape, dtype=self.dtype) for shape in out_shapes]
        if self.dtype != np.float64:
            raise InputError(f"{name}: out= needs the double build (this library is {self.code.precision})")
        if len(out) != len(out_shapes):
            raise InputError(f"{name}: out= needs {len(out_shapes)} arrays, got {len(out)}")
        return [checked_out(o, batch + shape, f"out[{k}]").reshape((n,) + shape)
                for k, (o, shape) in enumerate(zip(out, out_shapes))]

    @staticmethod
    def _input(arg, x) -> np.ndarray:
        arr = as_real_array(x, arg.name)
        if arr.ndim == 0 or arr.shape[-1] != arg.size:
            raise InputError(f"{arg.name} must have shape (..., {arg.size}), got {arr.shape}; one configuration per row")
        return arr

    def evaluate(self, q) -> CompiledDistances:
        """Distances (..., P) and Jacobians (..., P, nq) at configurations ``q`` (..., nq)."""
        (d, jac), _ = self.call("distances", q)
        return CompiledDistances(distances=d, jacobians=jac)

    def torque(self, q, v) -> np.ndarray:
        """Safety torque (..., nq) at (q, v) (eq. 9–10), from the compiled ``safety_torque``."""
        if "safety_torque" not in self._batch:
            raise InputError("this library was generated without a 'safety_torque' function")
        (tau,), _ = self.call("safety_torque", q, v)
        return tau

    def __repr__(self) -> str:
        return (f"CompiledModel(prefix={self.prefix!r}, nq={self.nq}, n_pairs={self.n_pairs}, "
                f"precision={self.code.precision!r}, library={str(self.library_path)!r})")


def _out_shape(spec: FunctionSpec, k: int) -> tuple[int, ...]:
    """Column vectors come back 1-D, everything else as (rows, cols)."""
    rows, cols = spec.outputs[k].shape
    return (rows,) if cols == 1 else (rows, cols)
