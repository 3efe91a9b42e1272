"""Segment–segment closest points and capsule–capsule distance (paper §II.B, eq. 1).

The closest points of two segments are found by the classic clamped solve of the 2×2 problem
``min_{s,t ∈ [0,1]} ‖(a0 + s d1) − (b0 + t d2)‖²`` (clamp the line solution for ``s``, solve ``t``
for it, clamp, solve ``s`` again for that ``t``, clamp), with explicit fallbacks for parallel and
zero-length segments. It is written once, as a sequence of elementary operations on an ``ops``
namespace (:class:`NumpyOps` here); every ``ops.where`` is one ``casadi.if_else`` and every
``ops.clip01`` is ``fmin(fmax(x, 0), 1)``, so a CasADi backend replays exactly the same steps.

Exact operation sequence (``·`` dot product, ``×`` cross product, all scalars per pair)::

    d1 = a1 − a0          d2 = b1 − b0          r = a0 − b0
    a = d1·d1   e = d2·d2   b = d1·d2   c = d1·r   f = d2·r
    m = d1 × d2           mm = m·m                       (mm = a e − b², computed stably)
    a_ok = a > TINY_SQ                                   (else segment A is a point)
    e_ok = e > TINY_SQ                                   (else segment B is a point)
    a_den = where(a_ok, a, 1)          e_den = where(e_ok, e, 1)
    skew = mm > PARALLEL_SQ · a · e + TINY_CROSS_SQ      (else parallel: |sin angle| ≤ 1e-14,
                                                          or ‖d1 × d2‖ ≤ 1e-30: a point-like segment)
    m_den = where(skew, mm, 1)
    s_line = where(skew, m·(d2 × r) / m_den, 0)          (= (b f − c e)/(a e − b²), line solution)
    s0 = where(a_ok, clip01(s_line), 0)
    t  = where(e_ok, clip01((b s0 + f) / e_den), 0)
    s  = where(a_ok, clip01((b t − c) / a_den), 0)
    p_a = a0 + s d1       p_b = b0 + t d2       distance = sqrt((p_b − p_a)·(p_b − p_a))

The final ``s`` is always re-solved for the clamped ``t``; this equals the textbook variant that
re-solves only when ``t`` was clamped (when ``t`` is interior, ``s0`` already minimises over ``s``)
and makes the last step exact for the returned ``t``. Writing ``s_line`` with the cross products
(Lagrange identity) avoids the cancellation of ``a e − b²`` for nearly parallel segments.

Divisions only ever see a "safe" denominator (``where`` selects 1 in the rejected branch), so no
branch, taken or not, produces inf/NaN for finite input (|coordinates| ≲ 1e75, so that the
fourth powers in ``m·(d2 × r)`` cannot overflow).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array

#: Squared length (m²) at or below which a segment is treated as a point (length ≤ 1e-15 m).
TINY_SQ = 1e-30
#: Segments are parallel when ‖d1 × d2‖² ≤ PARALLEL_SQ · ‖d1‖² ‖d2‖², i.e. |sin angle| ≤ 1e-14.
PARALLEL_SQ = 1e-28
#: Floor on ‖d1 × d2‖² (m⁴) for the skew branch, so the cross product is never a denormal.
TINY_CROSS_SQ = 1e-60
#: Segment distance (m) at or below which the segments are taken as intersecting (normal fallback).
TINY_DIST = 1e-15


class NumpyOps:
    """Elementary operations of the segment routine on batched ``(..., 3)`` / ``(...,)`` arrays.

    A CasADi backend provides the same methods on ``SX``/``MX`` 3-vectors and scalars
    (``where`` → ``if_else``, ``clip01`` → ``fmin(fmax(x, 0), 1)``, ``dot``/``cross`` → casadi's).
    """

    @staticmethod
    def dot(x, y):
        return (x * y).sum(axis=-1)

    @staticmethod
    def cross(x, y):
        """``x × y`` as ``(x1 y2 − x2 y1, x2 y0 − x0 y2, x0 y1 − x1 y0)`` (np.cross's formula, faster)."""
        return np.take(x, _I, -1) * np.take(y, _J, -1) - np.take(x, _J, -1) * np.take(y, _I, -1)

    @staticmethod
    def scale(k, v):
        """Scalar ``k`` (...,) times vector ``v`` (..., 3)."""
        return np.asarray(k)[..., None] * v

    @staticmethod
    def where(cond, x, y):
        """Scalar select; both branches are evaluated (as ``casadi.if_else`` without short-circuit)."""
        return np.where(cond, x, y)

    @staticmethod
    def vwhere(cond, x, y):
        """Vector select with a scalar condition (..., ) over (..., 3) branches."""
        return np.where(np.asarray(cond)[..., None], x, y)

    @staticmethod
    def clip01(x):
        return np.minimum(np.maximum(x, 0.0), 1.0)

    @staticmethod
    def sqrt(x):
        return np.sqrt(x)

    @staticmethod
    def unit(i: int):
        """The ``i``-th canonical basis vector (3,), broadcast against batched vectors."""
        v = np.zeros(3)
        v[i] = 1.0
        return v


_I = np.array([1, 2, 0])
_J = np.array([2, 0, 1])
NUMPY_OPS = NumpyOps()


def closest_parameters(a0, a1, b0, b1, ops: Any = NUMPY_OPS):
    """Segment parameters ``(s, t)`` in [0, 1] of the closest points (the sequence in the module
    docstring). Backend-generic: no validation, works on numpy arrays or CasADi expressions."""
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = ops.dot(d1, d1)
    e = ops.dot(d2, d2)
    b = ops.dot(d1, d2)
    c = ops.dot(d1, r)
    f = ops.dot(d2, r)
    m = ops.cross(d1, d2)
    mm = ops.dot(m, m)
    a_ok = a > TINY_SQ
    e_ok = e > TINY_SQ
    a_den = ops.where(a_ok, a, 1.0)
    e_den = ops.where(e_ok, e, 1.0)
    skew = mm > PARALLEL_SQ * a * e + TINY_CROSS_SQ
    m_den = ops.where(skew, mm, 1.0)
    s_line = ops.where(skew, ops.dot(m, ops.cross(d2, r)) / m_den, 0.0)
    s0 = ops.where(a_ok, ops.clip01(s_line), 0.0)
    t = ops.where(e_ok, ops.clip01((b * s0 + f) / e_den), 0.0)
    s = ops.where(a_ok, ops.clip01((b * t - c) / a_den), 0.0)
    return s, t


def contact_normal(a0, a1, b0, b1, point_a, point_b, ops: Any = NUMPY_OPS):
    """Unit normal from segment A to segment B and the segment distance.

    ``n = (p_b − p_a)/‖p_b − p_a‖`` when the segments are apart (distance > TINY_DIST). When they
    intersect, ``n`` is the normalised ``d1 × d2``; if they are also parallel (or zero-length),
    a unit vector perpendicular to ``d1`` (else ``d2``, else ``z``). Never NaN. Sequence::

        diff = p_b − p_a      dist = sqrt(diff·diff)     apart = dist > TINY_DIST
        m = d1 × d2   mm = m·m   skew = mm > PARALLEL_SQ · a · e + TINY_CROSS_SQ
        dir = vwhere(a > TINY_SQ, d1, vwhere(e > TINY_SQ, d2, x̂))
        u1 = dir × x̂   u2 = dir × ŷ   u = vwhere(u1·u1 ≥ u2·u2, u1, u2)
        n = vwhere(apart, diff / where(apart, dist, 1),
                   vwhere(skew, m / sqrt(where(skew, mm, 1)), u / sqrt(u·u)))
    """
    d1 = a1 - a0
    d2 = b1 - b0
    a = ops.dot(d1, d1)
    e = ops.dot(d2, d2)
    diff = point_b - point_a
    dist = ops.sqrt(ops.dot(diff, diff))
    apart = dist > TINY_DIST
    m = ops.cross(d1, d2)
    mm = ops.dot(m, m)
    skew = mm > PARALLEL_SQ * a * e + TINY_CROSS_SQ
    ex = ops.unit(0)
    ey = ops.unit(1)
    direction = ops.vwhere(a > TINY_SQ, d1, ops.vwhere(e > TINY_SQ, d2, ex))
    u1 = ops.cross(direction, ex)
    u2 = ops.cross(direction, ey)
    u = ops.vwhere(ops.dot(u1, u1) >= ops.dot(u2, u2), u1, u2)
    n_cross = ops.scale(1.0 / ops.sqrt(ops.where(skew, mm, 1.0)), m)
    n_perp = ops.scale(1.0 / ops.sqrt(ops.dot(u, u)), u)
    n_apart = ops.scale(1.0 / ops.where(apart, dist, 1.0), diff)
    normal = ops.vwhere(apart, n_apart, ops.vwhere(skew, n_cross, n_perp))
    return normal, dist


@dataclass(frozen=True)
class SegmentClosestPoints:
    """Closest points of two segments; arrays over the broadcast batch shape ``(...)``."""

    distance: np.ndarray  # (...,) ‖point_b − point_a‖ ≥ 0
    s: np.ndarray  # (...,) parameter on segment A, point_a = a0 + s (a1 − a0)
    t: np.ndarray  # (...,) parameter on segment B, point_b = b0 + t (b1 − b0)
    point_a: np.ndarray  # (..., 3)
    point_b: np.ndarray  # (..., 3)


@dataclass(frozen=True)
class CapsuleDistance:
    """Capsule–capsule distance, witness points and normal (paper §II.B).

    ``distance = ‖s_b − s_a‖ − ra − rb`` (negative when penetrating), ``point_a = s_a + ra n``,
    ``point_b = s_b − rb n``, so ``point_b − point_a = distance · normal`` always.

    ``normal`` is the direction in which the distance grows when capsule B moves: translating B by
    ``δ`` changes the distance by ``normal · δ`` to first order (and moving A by ``δ`` by
    ``−normal · δ``), whatever the sign of the distance. It is continuous through contact (it only
    depends on the segments) and stays a unit vector when the segments intersect.
    """

    distance: np.ndarray  # (...,)
    normal: np.ndarray  # (..., 3) unit, from A to B
    point_a: np.ndarray  # (..., 3) witness point on the surface of capsule A
    point_b: np.ndarray  # (..., 3) witness point on the surface of capsule B
    segment_distance: np.ndarray  # (...,) distance between the generating segments
    s: np.ndarray  # (...,) parameter of the segment witness point on A
    t: np.ndarray  # (...,) parameter of the segment witness point on B


def _check_points(a0, a1, b0, b1):
    names = ("a0", "a1", "b0", "b1")
    arrs = [as_finite_array(x, n, 3) for x, n in zip((a0, a1, b0, b1), names)]
    try:
        np.broadcast_shapes(*(x.shape for x in arrs))
    except ValueError:
        shapes = ", ".join(f"{n} {x.shape}" for n, x in zip(names, arrs))
        raise InputError(
            f"segment endpoints must broadcast to a common shape (..., 3), got {shapes}"
        ) from None
    return arrs


def segment_closest_points(a0, a1, b0, b1) -> SegmentClosestPoints:
    """Closest points between segments ``[a0, a1]`` and ``[b0, b1]``, batched over ``(..., 3)``.

    Exact to rounding in every case; deterministic in degenerate ones (parallel overlapping
    segments have a whole set of closest pairs: the one returned is the projection of ``a0``,
    clamped, onto B and back). Raises :class:`InputError` on bad shapes or non-finite values.
    """
    return _closest_points(*_check_points(a0, a1, b0, b1))


def _closest_points(a0, a1, b0, b1) -> SegmentClosestPoints:
    s, t = closest_parameters(a0, a1, b0, b1, NUMPY_OPS)
    point_a = a0 + NUMPY_OPS.scale(s, a1 - a0)
    point_b = b0 + NUMPY_OPS.scale(t, b1 - b0)
    diff = point_b - point_a
    distance = np.sqrt((diff * diff).sum(axis=-1))
    return SegmentClosestPoints(
        distance=distance, s=np.asarray(s), t=np.asarray(t), point_a=point_a, point_b=point_b
    )


def _check_radius(r, name: str) -> np.ndarray:
    arr = as_finite_array(r, name)
    if np.any(arr < 0):
        raise InputError(f"{name} must be ≥ 0 (a capsule radius), got min {arr.min()!r}")
    return arr


def capsule_distance(a0, a1, ra, b0, b1, rb) -> CapsuleDistance:
    """Signed distance between capsule A (segment ``[a0, a1]``, radius ``ra``) and capsule B.

    Batched: endpoints ``(..., 3)``, radii ``(...)`` or scalars, all broadcast together.
    See :class:`CapsuleDistance` for the outputs and the sign convention of the normal.
    """
    a0, a1, b0, b1 = _check_points(a0, a1, b0, b1)
    ra = _check_radius(ra, "ra")
    rb = _check_radius(rb, "rb")
    seg = _closest_points(a0, a1, b0, b1)
    try:
        np.broadcast_shapes(seg.distance.shape, ra.shape, rb.shape)
    except ValueError:
        raise InputError(
            f"radii must broadcast against the segment batch shape {seg.distance.shape}, "
            f"got ra {ra.shape}, rb {rb.shape}"
        ) from None
    normal, _ = contact_normal(a0, a1, b0, b1, seg.point_a, seg.point_b, NUMPY_OPS)
    distance = seg.distance - ra - rb
    point_a = seg.point_a + NUMPY_OPS.scale(ra, normal)
    point_b = seg.point_b - NUMPY_OPS.scale(rb, normal)
    return CapsuleDistance(
        distance=np.asarray(distance),
        normal=np.asarray(normal),
        point_a=point_a,
        point_b=point_b,
        segment_distance=seg.distance,
        s=seg.s,
        t=seg.t,
    )


def point_segment_distance(points, a, b) -> np.ndarray:
    """Distance from ``points`` (..., 3) to the segment ``[a, b]`` (broadcast (..., 3))."""
    points = as_finite_array(points, "points", 3)
    a = as_finite_array(a, "a", 3)
    b = as_finite_array(b, "b", 3)
    d = b - a
    dd = (d * d).sum(axis=-1)
    u = np.clip(((points - a) * d).sum(axis=-1) / np.where(dd > TINY_SQ, dd, 1.0), 0.0, 1.0)
    u = np.where(dd > TINY_SQ, u, 0.0)
    diff = points - a - u[..., None] * d
    return np.sqrt((diff * diff).sum(axis=-1))
