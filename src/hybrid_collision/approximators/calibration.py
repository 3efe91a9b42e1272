"""Conservative calibration of an approximator (paper §V-A).

The paper shifts the learned distance, d̃S = dS − d_off, with the smallest ``d_off`` for which no
colliding configuration of the calibration set is predicted free. A finite calibration set does not
guarantee that held-out colliding configurations are caught, so :func:`calibrate_offset` adds a
**local Lipschitz margin**:

    d_off = max_i [ raw(q_i) + safety · ‖∇raw(q_i)‖ · r_i ]

over the colliding calibration configurations ``q_i`` (colliding training points, surface points,
and the colliding end of every bisection bracket), where ``r_i`` is the sample spacing around
``q_i``: by default its distance to the 2k-th nearest other calibration point, torus metric on
periodic joints (see :func:`local_spacing`). Rationale: any colliding configuration q lies within
about r_i of some calibration point, and raw(q) ≤ raw(q_i) + ‖∇raw‖ r_i to first order. The spacing
is smallest exactly where the offset is decided (the surface, densely sampled by bisection), so the
margin stays small; points deep in collision have raw ≪ max and do not matter. This is a documented
heuristic, not a proof: the benchmark reports the false negatives left on a dense held-out grid
with and without it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from hybrid_collision.approximators.base import Approximator
from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array

MARGINS = ("lipschitz", "none")


@dataclass(frozen=True)
class Calibration:
    """Outcome of :func:`calibrate_offset` (radians for joint-space pairs)."""

    offset: float  # d_off applied: predict = raw − offset
    base_offset: float  # max raw over the calibration set (the paper's shift, no margin)
    margin: float  # offset − base_offset
    margin_kind: str
    safety: float
    n_points: int
    argmax: int  # calibration point that sets the offset
    median_spacing: float  # median r_i (0 without margin)
    max_gradient_norm: float  # max ‖∇raw‖ over the calibration set

    def to_dict(self) -> dict:
        return asdict(self)


def local_spacing(q: np.ndarray, periodic, box, neighbours: int | None = None) -> np.ndarray:
    """Distance of every row of ``q`` (N, k) to its ``neighbours``-th nearest other row (default
    2k; coincident rows skipped). Periodic joints use the torus metric (period = box width).

    Not the 1st neighbour: each bisection leaves a surface point and its colliding bracket end a
    tolerance apart, which says nothing about the gaps *between* bisections.
    """
    q = np.asarray(q, dtype=np.float64)
    box = np.asarray(box, dtype=np.float64)
    n_dims = q.shape[1]
    kth = 2 * n_dims if neighbours is None else int(neighbours)
    if kth < 1:
        raise InputError(f"neighbours must be ≥ 1, got {neighbours!r}")
    lo, width = box[:, 0], box[:, 1] - box[:, 0]
    per = np.asarray(periodic, dtype=bool)
    pts = q.copy()
    pts[:, per] = np.mod(pts[:, per] - lo[per], width[per])
    pts[:, per] = np.where(pts[:, per] >= width[per], 0.0, pts[:, per])  # fmod rounding to the period
    tree = cKDTree(pts, boxsize=np.where(per, width, 0.0) if per.any() else None)
    k = min(len(pts), kth + 4)
    dist, _ = tree.query(pts, k=k)
    dist = np.atleast_2d(dist)[:, 1:]
    dist = np.sort(np.where(dist > 0, dist, np.inf), axis=1)  # skip coincident points
    col = min(kth, dist.shape[1]) - 1
    out = dist[:, col] if col >= 0 else np.full(len(pts), np.inf)
    return np.where(np.isfinite(out), out, 0.0)


def calibrate_offset(
    approx: Approximator,
    q_collide,
    *,
    margin: str = "lipschitz",
    spacing: float | None = None,
    neighbours: int | None = None,
    safety: float = 1.0,
    apply: bool = True,
) -> Calibration:
    """Smallest conservative offset over the colliding configurations ``q_collide`` (N, k), plus a
    margin (see module doc). r_i is the distance to the ``neighbours``-th nearest other calibration
    point (default 2k); ``spacing`` overrides it with one value for every point.
    Sets ``approx.offset`` when ``apply``; returns the :class:`Calibration` record."""
    fm = approx._require_fitted()
    q = as_finite_array(q_collide, "q_collide", fm.n_dims).reshape(-1, fm.n_dims)
    if len(q) == 0:
        raise InputError("q_collide is empty: calibration needs the colliding configurations of the dataset")
    if margin not in MARGINS:
        raise InputError(f"margin must be one of {MARGINS}, got {margin!r}")
    if not (isinstance(safety, (int, float)) and math.isfinite(safety) and safety >= 0):
        raise InputError(f"safety must be a finite number ≥ 0, got {safety!r}")
    raw = approx.predict_raw(q)
    grad_norm = np.linalg.norm(approx.gradient(q), axis=-1)
    base = float(raw.max())
    if margin == "none":
        bound, r = raw, np.zeros(len(q))
    else:
        if spacing is None:
            r = local_spacing(q, fm.periodic, fm.box, neighbours)
        else:
            if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing >= 0):
                raise InputError(f"spacing must be a finite number ≥ 0 (radians), got {spacing!r}")
            r = np.full(len(q), float(spacing))
        bound = raw + safety * grad_norm * r
    i = int(np.argmax(bound))
    offset = float(bound[i])
    if apply:
        approx.offset = offset
    return Calibration(
        offset=offset,
        base_offset=base,
        margin=offset - base,
        margin_kind=margin,
        safety=float(safety),
        n_points=int(len(q)),
        argmax=i,
        median_spacing=float(np.median(r)),
        max_gradient_norm=float(grad_norm.max()),
    )


def count_false_negatives(approx: Approximator, q_collide) -> int:
    """Colliding configurations the (calibrated) approximator predicts free (d̃ > 0)."""
    return int(np.count_nonzero(approx.predict(q_collide) > 0.0))
