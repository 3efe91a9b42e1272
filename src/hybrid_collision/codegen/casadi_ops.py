"""The segment kernel's elementary operations on CasADi SX (the ``ops`` namespace of
:mod:`hybrid_collision.capsules.segment`).

``where`` is ``casadi.if_else`` (both branches evaluated, so every branch must be finite — the
kernel guarantees it), ``clip01`` is ``fmin(fmax(x, 0), 1)``. Replaying the numpy kernel with these
operations gives the same numbers to rounding.

:class:`CasadiOps` can also be told the *constant* squared length of a segment direction
(:meth:`CasadiOps.known_direction`): a capsule's axis ``R (b − a)`` keeps its length under any
rotation, so ``d1·d1`` is the constant ``‖b − a‖²`` to rounding and the kernel's tests
``d1·d1 > TINY_SQ`` become static. ``where`` with a Python/NumPy boolean (or a constant SX)
condition then picks its branch at generation time, and the degenerate branches of a capsule
that is known not to be degenerate disappear from the generated code.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: Squared lengths above this are "certainly not a point" after any rotation (the kernel's
#: TINY_SQ is 1e-30; rotation round-off changes a squared length by a relative ~1e-15).
STATIC_LENGTH_SQ = 1e-26


def _is_static(cond) -> bool:
    if isinstance(cond, (bool, np.bool_)):
        return True
    return isinstance(cond, ca.SX) and cond.is_constant()


def _static_value(cond) -> bool:
    if isinstance(cond, (bool, np.bool_)):
        return bool(cond)
    return bool(float(ca.DM(cond)) != 0.0)


class CasadiOps:
    """Elementary operations of the segment kernel on CasADi SX 3-vectors (3 × 1) and scalars."""

    def __init__(self) -> None:
        self._directions: list[tuple[ca.SX, ca.SX, float]] = []

    # -- static knowledge ------------------------------------------------------------------
    def known_direction(self, start: ca.SX, end: ca.SX, length_sq: float) -> None:
        """Declare that ``end − start`` has the constant squared length ``length_sq``: later
        ``dot(end − start, end − start)`` returns it as a number (when it is clearly 0 or clearly
        above :data:`STATIC_LENGTH_SQ`; in between the product is computed)."""
        length_sq = float(length_sq)
        if length_sq == 0.0 or length_sq > STATIC_LENGTH_SQ:
            self._directions.append((ca.SX(start), ca.SX(end), length_sq))

    def _known_length_sq(self, x) -> float | None:
        if not isinstance(x, ca.SX) or x.shape != (3, 1):
            return None
        if x.is_zero():
            return 0.0
        for start, end, length_sq in self._directions:
            if ca.is_equal(x, end - start, 1):
                return length_sq
        return None

    # -- the ops namespace -----------------------------------------------------------------
    def dot(self, x, y):
        if x is y or (isinstance(x, ca.SX) and isinstance(y, ca.SX) and ca.is_equal(x, y, 1)):
            known = self._known_length_sq(x)
            if known is not None:
                return known
        return ca.dot(x, y)

    @staticmethod
    def cross(x, y):
        return ca.cross(x, y)

    @staticmethod
    def sqrt(x):
        return ca.sqrt(x)

    @staticmethod
    def scale(k, v):
        return k * v

    @staticmethod
    def where(cond, x, y):
        if _is_static(cond):
            return x if _static_value(cond) else y
        return ca.if_else(cond, x, y)

    vwhere = where

    @staticmethod
    def clip01(x):
        return ca.fmin(ca.fmax(x, 0.0), 1.0)

    @staticmethod
    def unit(i: int):
        v = ca.SX(3, 1)
        v[i] = 1.0
        return v
