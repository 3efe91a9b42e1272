"""Checks on numeric input shared by every public function."""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np

from hybrid_collision.errors import InputError


_REFUSED_KINDS = {"b": "booleans", "c": "complex numbers (the imaginary part would be lost)",
                  "U": "text", "S": "text", "M": "dates", "m": "time spans", "V": "raw records"}


def as_real_array(x, name: str) -> np.ndarray:
    """``x`` as a float64 array if it holds real numbers (ints or floats); booleans, complex numbers,
    text and ``None`` are refused by name rather than converted."""
    try:
        raw = x if isinstance(x, np.ndarray) else np.asarray(x)
        if raw.dtype.kind == "O" and any(v is None for v in raw.flat):
            raise TypeError("it holds None")
        arr = raw.astype(np.float64, copy=False) if raw.dtype.kind not in _REFUSED_KINDS else None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array, got {type(x).__name__}: {exc}") from None
    if arr is None:
        what = _REFUSED_KINDS[raw.dtype.kind]
        raise InputError(f"{name} must be a numeric array of real numbers, got {what} ({raw.dtype})")
    return arr


def as_finite_array(x, name: str, last_dim: int | tuple[int, ...] | None = None) -> np.ndarray:
    """``x`` as a float64 array with a last axis of ``last_dim`` (one of, if a tuple), all finite."""
    arr = as_real_array(x, name)
    if last_dim is not None:
        allowed = (last_dim,) if isinstance(last_dim, int) else tuple(dict.fromkeys(last_dim))
        if arr.ndim == 0 or arr.shape[-1] not in allowed:
            want = " or ".join(str(a) for a in allowed)
            raise InputError(
                f"{name} must have shape (..., {want}), got {arr.shape}; "
                f"pass one configuration per row"
            )
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InputError(f"{name} contains a non-finite value (NaN or inf) at index {bad}")
    return arr


def is_finite_real(value) -> bool:
    """True for a finite int or float (numpy scalars too); False for a bool, text, NaN or ±inf."""
    return (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            and bool(np.isfinite(value)))


def bool_list(value, name: str) -> tuple[bool, ...]:
    """``value`` as a tuple of bools if it is a list (tuple, array) of true/false values, one per
    joint; text, a single bool, numbers or ``None`` entries are refused by name rather than converted."""
    entries = value.tolist() if isinstance(value, np.ndarray) and value.ndim == 1 else value
    if not isinstance(entries, (list, tuple)) or not all(isinstance(v, (bool, np.bool_)) for v in entries):
        raise InputError(f"{name} must be a list of true/false, one per joint, got {value!r}")
    return tuple(bool(v) for v in entries)


def int_at_least(value, name: str, minimum: int) -> int:
    """``value`` as an int if it is a whole number ≥ ``minimum`` (not a bool, a float or text); else an
    :class:`InputError` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        want = "a positive integer" if minimum == 1 else f"an integer ≥ {minimum}"
        raise InputError(f"{name} must be {want}, got {value!r}")
    return int(value)


def positive_int(value, name: str) -> int:
    """``value`` as an int if it is a whole number ≥ 1 (:func:`int_at_least`)."""
    return int_at_least(value, name, 1)


def checked_out(array, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``array`` if it is a writeable C-contiguous float64 array of ``shape`` (an ``out=`` buffer);
    else an :class:`InputError` naming it."""
    if (not isinstance(array, np.ndarray) or array.dtype != np.float64 or array.shape != shape
            or not array.flags.c_contiguous or not array.flags.writeable):
        got = f"{array.dtype} array of shape {array.shape}" if isinstance(array, np.ndarray) else type(array).__name__
        raise InputError(f"{name} must be a writeable C-contiguous float64 array of shape {shape}, got {got}")
    return array


def physical_memory() -> int | None:
    """This machine's physical memory in bytes (None where the system does not tell)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes as a short text: ``'512 bytes'``, ``'1.5 GB'`` (powers of 1000)."""
    for unit in ("bytes", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.3g} {unit}"
        n /= 1000
    raise AssertionError("unreachable")


def check_memory(nbytes: float, what: str, fix: Callable[[int], str]) -> None:
    """Refuse (:class:`InputError`) what needs an estimated ``nbytes`` when this machine has less
    physical memory; ``fix(memory)`` says how to lower it."""
    memory = physical_memory()
    if memory is not None and nbytes > memory:
        raise InputError(f"{what} needs about {format_bytes(nbytes)} of memory, more than this machine's "
                         f"{format_bytes(memory)}; {fix(memory)}")
