"""Symbolic distance and Jacobian row of one capsule pair (paper §II-B, §II-C, eq. 2–3).

A body with several capsules gives one row per capsule pair (``A#0:B``, ``A#1:B``, …): each row is
an ordinary capsule pair here, with the capsule it names (:func:`row_capsule`).

Distance: the shared segment kernel (:func:`~hybrid_collision.capsules.segment.closest_parameters`)
gives the witness parameters, then ``d = ‖s_b − s_a‖ − r_a − r_b``. The normal is selected exactly
as :func:`~hybrid_collision.capsules.segment.contact_normal` selects it (apart: the witness
direction; intersecting: ``d1 × d2``; intersecting and parallel: a vector perpendicular to the
axis), but the three candidates are normalised by **one** square root (select first, then
normalise), and that root is also the segment distance.

Jacobian (envelope theorem: the witness parameters are held fixed, nothing is differentiated
through the clamped solve). Eq. 3 with eq. 2 at the witness points gives, per joint column j,
``J_j = n · (v_j(p_b) − v_j(p_a))`` with ``v_j(p) = a_j × (p − o_j)`` for a revolute joint on the
body's path (``a_j`` its world axis, ``o_j`` its origin), ``a_j`` for a prismatic one. Two
consequences are used:

* ``p_b − p_a = d n``, so a joint on the paths of *both* bodies contributes
  ``n · (a_j × d n) = 0``: those columns are structural zeros (and the radii drop out, as the
  paper notes);
* ``n · (a_j × (p − o_j)) = a_j · (p × n) − n · (a_j × o_j)`` is the same for every point ``p``
  of the normal line, so one ``w = s_a × n`` per pair and one ``m_j = a_j × o_j`` per joint
  (shared by all pairs) give each column with 6 products:
  ``J_j = ±(a_j · w − n · m_j)`` (``+`` for joints moving only B, ``−`` for joints moving only A).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hybrid_collision.capsules.segment import (
    NUMPY_OPS,
    PARALLEL_SQ,
    TINY_CROSS_SQ,
    TINY_DIST,
    TINY_SQ,
    closest_parameters,
)
from hybrid_collision.codegen.kinematics import SymbolicKinematics
from hybrid_collision.errors import ConfigError

#: Squared segment distance at or below which the segments intersect (``TINY_DIST²``).
TINY_DIST_SQ = TINY_DIST * TINY_DIST


def contact_normal_one_sqrt(a0, a1, b0, b1, point_a, point_b, ops: Any = NUMPY_OPS):
    """Unit normal from segment A to segment B and the segment distance, with a single square root.

    Same selection as :func:`~hybrid_collision.capsules.segment.contact_normal` (never NaN)::

        diff = p_b − p_a   dd = diff·diff   apart = dd > TINY_DIST²
        m = d1 × d2        mm = m·m         skew = mm > PARALLEL_SQ · a · e + TINY_CROSS_SQ
        dir = d1 if a > TINY_SQ else (d2 if e > TINY_SQ else x̂)
        u = dir × x̂ or dir × ŷ, the longer      uu = u·u
        g, gg = (diff, dd) if apart else ((m, mm) if skew else (u, uu))
        root = sqrt(gg)    n = g / root     distance = root if apart else 0

    The returned distance is exact (``sqrt(dd)``) when the segments are apart and 0 when they
    intersect (the kernel's value there is ≤ TINY_DIST = 1e-15).
    """
    d1 = a1 - a0
    d2 = b1 - b0
    a = ops.dot(d1, d1)
    e = ops.dot(d2, d2)
    diff = point_b - point_a
    dd = ops.dot(diff, diff)
    apart = dd > TINY_DIST_SQ
    m = ops.cross(d1, d2)
    mm = ops.dot(m, m)
    skew = mm > PARALLEL_SQ * a * e + TINY_CROSS_SQ
    ex = ops.unit(0)
    ey = ops.unit(1)
    direction = ops.vwhere(a > TINY_SQ, d1, ops.vwhere(e > TINY_SQ, d2, ex))
    u1 = ops.cross(direction, ex)
    u2 = ops.cross(direction, ey)
    uu1 = ops.dot(u1, u1)
    uu2 = ops.dot(u2, u2)
    first = uu1 >= uu2
    u = ops.vwhere(first, u1, u2)
    uu = ops.where(first, uu1, uu2)
    g = ops.vwhere(apart, diff, ops.vwhere(skew, m, u))
    gg = ops.where(apart, dd, ops.where(skew, mm, uu))
    root = ops.sqrt(gg)
    normal = ops.scale(1.0 / root, g)
    distance = ops.where(apart, root, 0.0)
    return normal, distance


@dataclass(frozen=True)
class SymbolicCapsule:
    """A body's capsule in world coordinates: segment endpoints (SX 3 × 1), radius, the joint the
    body hangs on, and the segment's squared length in the link frame (a constant)."""

    body: str
    joint: int
    start: ca.SX
    end: ca.SX
    radius: float
    length_sq: float


def row_capsule(capsules, body: str, index: int | None, row: str):
    """The capsule a row names: the body's only one (``index`` None) or capsule ``index`` of several."""
    from hybrid_collision.capsules.model import capsules_of

    if body not in capsules:
        raise ConfigError(f"capsule pair {row!r}: no capsule for body {body!r}")
    caps = capsules_of(capsules[body], body)
    if (index is None) != (len(caps) == 1) or (index is not None and not 0 <= index < len(caps)):
        raise ConfigError(f"capsule pair {row!r}: body {body!r} has {len(caps)} capsule(s), the row names {index!r}")
    return caps[0 if index is None else index]


def symbolic_capsule(kin: SymbolicKinematics, frame_id: int, body: str, capsule, ops) -> SymbolicCapsule:
    """World endpoints ``R a + p``, ``R a + p + R (b − a)`` of ``capsule`` (link frame of ``frame_id``); tells
    ``ops`` the constant squared length of the axis (see :meth:`CasadiOps.known_direction`)."""
    rot, pos = kin.frame_placement(frame_id)
    a = np.asarray(capsule.a, dtype=float).reshape(3, 1)
    b = np.asarray(capsule.b, dtype=float).reshape(3, 1)
    start = ca.mtimes(rot, ca.DM(a)) + pos
    # end = start + R (b − a): CasADi folds (start + x) − start to x, so the kernel's
    # d1 = end − start is the rotated constant axis (no translation added and taken away again)
    end = start if np.array_equal(a, b) else start + ca.mtimes(rot, ca.DM(b - a))
    length_sq = float(np.sum((b - a) ** 2))
    if hasattr(ops, "known_direction"):
        ops.known_direction(start, end, length_sq)
    joint = int(kin.model.frames[frame_id].parentJoint)
    return SymbolicCapsule(body, joint, start, end, float(capsule.radius), length_sq)


@dataclass(frozen=True)
class PairTerms:
    """Symbolic distance (scalar), Jacobian row (1 × n, structurally sparse) and the pieces."""

    distance: ca.SX
    jacobian: ca.SX
    normal: ca.SX
    point_a: ca.SX
    point_b: ca.SX
    s: ca.SX
    t: ca.SX


class JointMoments:
    """``m_j = a_j × o_j`` per revolute joint (world axis × origin), built once and shared."""

    def __init__(self, kin: SymbolicKinematics) -> None:
        self.kin = kin
        self._moments: dict[int, ca.SX] = {}

    def __call__(self, joint_id: int) -> ca.SX:
        if joint_id not in self._moments:
            axis = self.kin.joint_axis_world(joint_id)
            origin = self.kin.joint_placement(joint_id)[1]
            self._moments[joint_id] = ca.cross(axis, origin)
        return self._moments[joint_id]


def jacobian_row(kin: SymbolicKinematics, moments: JointMoments, normal, point, joint_a: int, joint_b: int) -> ca.SX:
    """Row ``∂d/∂q`` (1 × n) of a pair whose normal line passes through ``point`` with direction
    ``normal`` (module docstring): columns of joints moving exactly one of the two bodies."""
    support_a = set(kin.support(joint_a))
    support_b = set(kin.support(joint_b))
    w = ca.cross(point, normal)
    row = ca.SX(1, kin.nq)
    for j in sorted(support_a ^ support_b):
        axis = kin.axes[j]
        a = kin.joint_axis_world(j)
        if axis.kind == "revolute":
            value = ca.dot(a, w) - ca.dot(normal, moments(j))
        else:
            value = ca.dot(normal, a)
        kin.add_column(row, j, value if j in support_b else -value)  # a mimic joint adds to its leader
    return row


def capsule_pair_terms(
    kin: SymbolicKinematics, moments: JointMoments, cap_a: SymbolicCapsule, cap_b: SymbolicCapsule, ops
) -> PairTerms:
    """Distance ``‖s_b − s_a‖ − r_a − r_b`` and its Jacobian row (eq. 2–3) of one capsule pair."""
    a0, a1, b0, b1 = cap_a.start, cap_a.end, cap_b.start, cap_b.end
    s, t = closest_parameters(a0, a1, b0, b1, ops)
    point_a = a0 + ops.scale(s, a1 - a0)
    point_b = b0 + ops.scale(t, b1 - b0)
    normal, seg_distance = contact_normal_one_sqrt(a0, a1, b0, b1, point_a, point_b, ops)
    distance = seg_distance - (cap_a.radius + cap_b.radius)
    row = jacobian_row(kin, moments, normal, point_a, cap_a.joint, cap_b.joint)
    return PairTerms(distance, row, normal, point_a, point_b, ca.SX(s), ca.SX(t))
