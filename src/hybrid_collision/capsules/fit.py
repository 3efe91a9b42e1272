"""Minimal-volume capsule that conservatively covers a vertex cloud (paper §II.A).

Every vertex is inside the fitted capsule by construction: whatever the optimiser returns, the
radius is finally set to the largest vertex-to-segment distance. Because the distance to a segment
is convex in the point, covering the convex hull's vertices covers the whole mesh, so the optimiser
only sees the hull (a few hundred points), while the final radius is measured on every vertex.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, QhullError

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.segment import point_segment_distance
from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array


def _check_vertices(vertices) -> np.ndarray:
    v = as_finite_array(vertices, "vertices", 3)
    if v.ndim != 2:
        raise InputError(f"vertices must be an (N, 3) array, got shape {v.shape}")
    if v.shape[0] == 0:
        raise InputError("vertices is empty: a capsule needs at least one vertex to cover")
    return v


def coverage_margin(capsule: Capsule, vertices) -> float:
    """``max_i d(v_i, segment) − radius`` (m); ≤ 0 means every vertex is inside the capsule."""
    v = _check_vertices(vertices)
    return float(np.max(point_segment_distance(v, capsule.a, capsule.b)) - capsule.radius)


def _hull_points(v: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull (all points if the cloud is flat or tiny)."""
    if v.shape[0] < 5:
        return v
    try:
        return v[ConvexHull(v).vertices]
    except QhullError:  # flat or collinear cloud: no 3-D hull
        return np.unique(v, axis=0)


def _trimmed_segment(x: np.ndarray, origin: np.ndarray, axis: np.ndarray, radius: float):
    """Shortest segment on the line ``origin + h axis`` whose radius-``radius`` capsule covers
    ``x`` (requires radius ≥ every distance to the line). Closed form: a vertex at height ``h_i``
    and distance ``ρ_i`` from the line is covered iff ``h_a ≤ h_i + w_i`` and ``h_b ≥ h_i − w_i``
    with ``w_i = sqrt(r² − ρ_i²)``."""
    rel = x - origin
    h = rel @ axis
    perp = rel - h[:, None] * axis
    rho2 = np.sum(perp * perp, axis=1)
    w = np.sqrt(np.maximum(radius * radius - rho2, 0.0))
    h_a, h_b = np.min(h + w), np.max(h - w)
    if h_a > h_b:  # a sphere suffices: any height in [h_b, h_a]
        h_a = h_b = 0.5 * (h_a + h_b)
    return origin + h_a * axis, origin + h_b * axis


def _finalise(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> Capsule:
    """Trim the segment on its own line for its radius, then set the radius to the exact largest
    vertex distance (conservative by construction)."""
    radius = float(np.max(point_segment_distance(v, a, b)))
    length = np.linalg.norm(b - a)
    if length > 0:
        axis = (b - a) / length
        # inflate by a relative 1e-12 so rounding in the trim cannot push a vertex out of reach
        a2, b2 = _trimmed_segment(v, a, axis, radius * (1 + 1e-12))
        r2 = float(np.max(point_segment_distance(v, a2, b2)))
        if _volume(r2, np.linalg.norm(b2 - a2)) <= _volume(radius, length):
            a, b, radius = a2, b2, r2
    return Capsule(a=a, b=b, radius=radius)


def _volume(r: float, length: float) -> float:
    return math.pi * r * r * length + 4.0 / 3.0 * math.pi * r**3


def pca_capsule(vertices) -> Capsule:
    """The starting capsule: axis = principal direction of the hull vertices through their
    centroid, radius = largest distance to that axis, endpoints = the projected extent trimmed
    so the end caps just cover it; then made exactly conservative as in :func:`fit_capsule`."""
    v = _check_vertices(vertices)
    x = _hull_points(v)
    origin = x.mean(axis=0)
    rel = x - origin
    if np.max(np.abs(rel)) == 0:
        return Capsule(a=origin, b=origin, radius=float(np.max(np.linalg.norm(v - origin, axis=1))))
    _, _, vt = np.linalg.svd(rel, full_matrices=False)
    axis = vt[0]
    perp = rel - (rel @ axis)[:, None] * axis
    radius = float(np.sqrt(np.max(np.sum(perp * perp, axis=1))))
    a, b = _trimmed_segment(x, origin, axis, radius)
    return _finalise(v, a, b)


def _refine(x: np.ndarray, start: Capsule, maxiter: int) -> tuple[np.ndarray, np.ndarray] | None:
    """SLSQP on (a, b, r) in normalised coordinates: min volume s.t. r² − d(x_i, [a, b])² ≥ 0."""
    center = x.mean(axis=0)
    scale = float(np.max(np.linalg.norm(x - center, axis=1)))
    if scale == 0:
        return None
    y = (x - center) / scale
    z0 = np.concatenate([(start.a - center) / scale, (start.b - center) / scale, [start.radius / scale]])
    v0 = _volume(z0[6], np.linalg.norm(z0[3:6] - z0[0:3]))
    if v0 <= 0:
        return None

    def objective(z):
        a, b, r = z[0:3], z[3:6], z[6]
        ab = b - a
        length = np.linalg.norm(ab)
        unit = ab / length if length > 1e-12 else np.zeros(3)
        val = (math.pi * r * r * length + 4.0 / 3.0 * math.pi * r**3) / v0
        grad = np.empty(7)
        grad[0:3] = -math.pi * r * r * unit / v0
        grad[3:6] = math.pi * r * r * unit / v0
        grad[6] = (2.0 * math.pi * r * length + 4.0 * math.pi * r * r) / v0
        return val, grad

    def _residuals(z):
        a, b, r = z[0:3], z[3:6], z[6]
        ab = b - a
        l2 = ab @ ab
        u = np.clip(((y - a) @ ab) / l2, 0.0, 1.0) if l2 > 1e-24 else np.zeros(len(y))
        w = y - a - u[:, None] * ab
        return a, b, r, u, w

    def constraint(z):
        _, _, r, _, w = _residuals(z)
        return r * r - np.sum(w * w, axis=1)

    def constraint_jac(z):
        _, _, r, u, w = _residuals(z)
        jac = np.empty((len(y), 7))
        jac[:, 0:3] = 2.0 * (1.0 - u)[:, None] * w
        jac[:, 3:6] = 2.0 * u[:, None] * w
        jac[:, 6] = 2.0 * r
        return jac

    bounds = [(None, None)] * 6 + [(0.0, None)]
    res = minimize(
        objective,
        z0,
        jac=True,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": constraint, "jac": constraint_jac}],
        options={"maxiter": maxiter, "ftol": 1e-12},
    )
    if not np.all(np.isfinite(res.x)):
        return None
    return center + scale * res.x[0:3], center + scale * res.x[3:6]


def fit_capsule(vertices, *, maxiter: int = 300) -> Capsule:
    """Minimal-volume capsule covering every vertex of an (N, 3) cloud (link frame, m).

    PCA start (:func:`pca_capsule`), SLSQP refinement of the 7 parameters (endpoints, radius) on
    the convex-hull vertices, then the radius is set to the exact largest vertex distance, so
    :func:`coverage_margin` is ≤ 0 up to round-off. Never returns a larger volume than the start.
    Deterministic (no randomness).
    """
    v = _check_vertices(vertices)
    start = pca_capsule(v)
    refined = _refine(_hull_points(v), start, maxiter)
    if refined is None:
        return start
    candidate = _finalise(v, *refined)
    return candidate if candidate.volume < start.volume else start
