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
from hybrid_collision.files import state_digest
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


# ----------------------------------------------------------------------------------------------
# several capsules per body

#: Most capsules one body may carry: each one multiplies the rows of the body's pairs.
MAX_CAPSULES_PER_BODY = 8

#: Default share of the union's volume an extra capsule must save (:func:`fit_body_capsules`).
#: The savings of a second capsule on the example-robot-data bodies fall in two groups: ≤ 21 %
#: (Solo12 legs 8–12 %, shoulders 10 %; g1 torso with head 16 %, knees and wrists 13 %; panda
#: links 0–6 ≤ 21 %) and ≥ 27 % (g1 ankle pitch 27 %, panda link 7 with the hand 38 %, Solo12
#: base 48 %); a third capsule saves ≤ 23 % on each of the latter (panda link 7 22.6 %, Solo12
#: base 18 %). The threshold sits in the gap.
MIN_SAVING = 0.25

#: Cut positions tried along each principal axis, as fractions of the part's extent.
_CUT_FRACTIONS = np.linspace(0.1, 0.9, 9)


def check_capsule_count(count, where: str = "count", max_count: int = MAX_CAPSULES_PER_BODY) -> int:
    """``count`` as an int in [1, max_count]; anything else (bool, float, text, 0, huge) is refused."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= max_count:
        raise InputError(f"{where} must be a whole number of capsules from 1 to {max_count}, got {count!r}; "
                         f"write e.g. count = 2 (1 is one capsule around the whole body)")
    return int(count)


def union_coverage_margin(capsules, vertices) -> float:
    """``max_i min_c (d(v_i, segment_c) − r_c)`` (m); ≤ 0 means every vertex is inside the union.
    For one capsule this is :func:`coverage_margin`."""
    v = _check_vertices(vertices)
    caps = list(capsules)
    if not caps:
        raise InputError("union_coverage_margin needs at least one capsule")
    if len(caps) == 1:
        return coverage_margin(caps[0], v)
    gaps = np.stack([point_segment_distance(v, c.a, c.b) - c.radius for c in caps])
    return float(np.max(np.min(gaps, axis=0)))


def _uniform_in_capsule(capsule: Capsule, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniformly distributed inside ``capsule`` (link frame): the cylinder or the two
    caps chosen by their share of the volume, each sampled exactly (no rejection)."""
    r, length = capsule.radius, capsule.length
    cyl = math.pi * r * r * length
    in_cyl = rng.random(n) < cyl / (cyl + 4.0 / 3.0 * math.pi * r**3)
    local = np.empty((n, 3))
    m = int(in_cyl.sum())
    rho, phi = r * np.sqrt(rng.random(m)), 2.0 * math.pi * rng.random(m)
    local[in_cyl] = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), length * (rng.random(m) - 0.5)])
    k = n - m
    ball = rng.normal(size=(k, 3))
    ball *= (r * np.cbrt(rng.random(k)) / np.linalg.norm(ball, axis=1))[:, None]
    ball[:, 2] += np.sign(ball[:, 2]) * 0.5 * length  # upper half-ball → cap at b, lower → cap at a
    local[~in_cyl] = ball
    rot, center = capsule.frame()
    return local @ rot.T + center


def union_volume(capsules, *, samples: int = 20_000, seed: int = 0) -> float:
    """Volume (m³) of the union of ``capsules``: exact for one, else ``Σ_c V_c · mean(1 / n(p))``
    over ``samples`` points ``p`` uniform in each capsule ``c``, ``n(p)`` the number of capsules
    containing ``p`` (unbiased; fixed seed, so deterministic). Relative error ≈ overlap / √samples."""
    caps = list(capsules)
    if len(caps) == 1:
        return caps[0].volume
    rng = np.random.default_rng(seed)
    total = 0.0
    for c in caps:
        if c.volume == 0:
            continue
        p = _uniform_in_capsule(c, samples, rng)
        inside = sum((point_segment_distance(p, o.a, o.b) <= o.radius).astype(int) for o in caps)
        total += c.volume * float(np.mean(1.0 / np.maximum(inside, 1)))
    return total


def _principal_axes(x: np.ndarray) -> np.ndarray:
    """Rows: the principal directions of ``x`` (3, 3), signs fixed (largest component positive)."""
    _, _, vt = np.linalg.svd(x - x.mean(axis=0), full_matrices=False)
    axes = np.zeros((3, 3))
    axes[: len(vt)] = vt
    for i in range(3):
        if not np.any(axes[i]):
            axes[i, i] = 1.0
        j = int(np.argmax(np.abs(axes[i])))
        axes[i] *= np.sign(axes[i, j])
    return axes


def _hull_edges(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (M, 3) of the convex hull of ``x`` and index pairs (E, 2) among them that include
    every edge of the hull (the edges of its triangulated facets; for a flat or collinear cloud,
    every pair of the extreme points of its 2-D hull)."""
    try:
        hull = ConvexHull(x)
    except QhullError:  # flat or collinear: the extreme points of the 2-D hull in its plane
        rel = x - x.mean(axis=0)
        plane = rel @ _principal_axes(x)[:2].T
        try:
            corners = x[ConvexHull(plane).vertices]
        except QhullError:  # collinear: the two ends
            h = rel @ _principal_axes(x)[0]
            corners = x[[int(np.argmin(h)), int(np.argmax(h))]]
        corners = np.unique(corners, axis=0)
        i, j = np.triu_indices(len(corners), 1)
        return corners, np.column_stack([i, j])
    simplices = hull.simplices
    edges = np.vstack([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [0, 2]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    index = -np.ones(len(x), dtype=int)
    index[hull.vertices] = np.arange(len(hull.vertices))
    return x[hull.vertices], index[edges]


def _cut(points: np.ndarray, edges: np.ndarray, axis: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """The vertices of the two convex pieces of ``hull(points)`` on either side of the plane
    ``x · axis = level``: the hull vertices on that side plus the points where hull edges cross
    the plane (shared by both pieces), so the two pieces together are the whole hull."""
    s = points @ axis - level
    i, j = edges[:, 0], edges[:, 1]
    crossing = (s[i] < 0) != (s[j] < 0)
    i, j = i[crossing], j[crossing]
    w = s[i] / (s[i] - s[j])
    on_plane = points[i] + w[:, None] * (points[j] - points[i])
    return np.vstack([points[s <= 0], on_plane]), np.vstack([points[s > 0], on_plane])


def _split(part: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, Capsule, Capsule] | None:
    """The best cut of the convex hull of ``part`` in two by a plane normal to one of its
    principal axes: every candidate cut (:data:`_CUT_FRACTIONS` of each axis) gets the full fit of
    its two pieces, and the one whose two capsules have the smallest union volume wins (two
    side-by-side capsules of a box overlap a lot but follow its flat faces more closely than one;
    the sum of their volumes would count the overlap twice). Returns ``(union volume, points of
    piece 1, of piece 2, capsule 1, capsule 2)``, or ``None`` if the part is a single point."""
    points, edges = _hull_edges(part)
    if len(points) < 2:
        return None
    best = None
    for axis in _principal_axes(points):
        h = points @ axis
        lo, hi = float(h.min()), float(h.max())
        if hi - lo <= 1e-9 * max(1.0, float(np.max(np.abs(points)))):
            continue
        for fraction in _CUT_FRACTIONS:
            first, second = _cut(points, edges, axis, lo + fraction * (hi - lo))
            cap_first, cap_second = fit_capsule(first), fit_capsule(second)
            total = union_volume([cap_first, cap_second])
            if best is None or total < best[0]:
                best = (total, first, second, cap_first, cap_second)
    return best


def _pieces(vertices) -> list[np.ndarray]:
    """A body's vertices as checked clouds: one (N, 3) cloud, or a list of them (one per geometry)."""
    if isinstance(vertices, (list, tuple)) and vertices and all(
            isinstance(p, np.ndarray) and p.ndim == 2 for p in vertices):
        return [_check_vertices(p) for p in vertices]
    return [_check_vertices(vertices)]


def _cut_fits(parts: list[np.ndarray], capsules: list[Capsule], max_count: int):
    """Yield the capsules for k = len(parts), …, max_count. Each piece is a convex hull with its own
    capsule; each step cuts in two the piece whose best cut (:func:`_split`) saves the most volume.
    A capsule covers its piece (it covers the piece's vertices and is convex), so the union covers
    every piece, every mesh face included."""
    parts, capsules = list(parts), list(capsules)
    yield list(capsules)
    splits: dict[int, tuple | None] = {}
    while len(capsules) < max_count:
        for i, part in enumerate(parts):
            if i not in splits:
                splits[i] = _split(part)
        options = [(capsules[i].volume - s[0], -i) for i, s in splits.items() if s is not None]
        if not options:
            raise InputError(f"the vertices are a single point: ask for 1 capsule, not {max_count}")
        i = -max(options)[1]
        _, first, second, cap_first, cap_second = splits[i]
        parts[i], capsules[i] = first, cap_first
        parts.append(second)
        capsules.append(cap_second)
        del splits[i]  # its two pieces are examined on the next step
        yield list(capsules)


def _geometry_groups(pieces: list[np.ndarray]) -> dict[int, tuple[list[np.ndarray], list[Capsule]]]:
    """Groups of a body's geometries for every count from len(pieces) down to 1, each group
    with its capsule: one per geometry, then repeatedly the two groups whose merged capsule
    (ranked by the cheap PCA capsule) adds the least volume are merged."""
    groups = list(pieces)
    capsules = [fit_capsule(p) for p in groups]
    out = {len(groups): (list(groups), list(capsules))}
    while len(groups) > 1:
        best = None
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                cost = pca_capsule(np.vstack([groups[i], groups[j]])).volume - capsules[i].volume - capsules[j].volume
                if best is None or cost < best[0]:
                    best = (cost, i, j)
        _, i, j = best
        groups[i] = np.vstack([groups[i], groups[j]])
        capsules[i] = fit_capsule(groups[i])
        del groups[j], capsules[j]
        out[len(groups)] = (list(groups), list(capsules))
    return out


def _greedy_fits(pieces: list[np.ndarray], max_count: int):
    """Yield the capsules for k = 1, 2, …, max_count: the body's convex hull cut into k convex
    pieces (:func:`_cut_fits`), or — for a body of several geometries (a shin and a foot sphere)
    — its geometries grouped into k, then cut further (:func:`_cut_fits`), whichever union has the
    smaller volume (:func:`union_volume`). One capsule covers the whole hull either way. ``pieces``:
    checked clouds (:func:`_pieces`)."""
    whole = pieces[0] if len(pieces) == 1 else np.vstack(pieces)
    from_hull = _cut_fits([whole], [fit_capsule(whole)], max_count)
    yield next(from_hull)
    if len(pieces) == 1 or max_count == 1:
        yield from from_hull
        return
    groups = _geometry_groups(pieces)
    from_geometries = None
    for k in range(2, max_count + 1):
        cut = next(from_hull, None)
        if k in groups:
            grouped = groups[k][1]
        else:
            if from_geometries is None:
                parts, caps = groups[len(pieces)]
                from_geometries = _cut_fits(parts, caps, max_count)
                next(from_geometries)  # its first is the geometries' own capsules (k = len(pieces))
            grouped = next(from_geometries, None)
        options = [fits for fits in (cut, grouped) if fits is not None]
        if not options:
            raise InputError(f"the vertices are a single point: ask for 1 capsule, not {max_count}")
        yield min(options, key=union_volume) if len(options) > 1 else options[0]


#: fitted capsules by the digest of the clouds and the fit's parameters (files.state_digest): both
#: fits are deterministic and cost seconds per body with their cut search, and init, build and a
#: user's session refit the same bodies
_FIT_CACHE: dict[str, tuple[Capsule, ...]] = {}
_FIT_CACHE_SIZE = 512


def _cached(pieces: list[np.ndarray], params: tuple, fit) -> list[Capsule]:
    """``fit()`` for these clouds and parameters, computed once per process (capsules are immutable:
    their endpoints are read-only arrays, so the cached ones are handed out as they are)."""
    key = state_digest({"fit": list(params)}, {f"{i:06d}": piece for i, piece in enumerate(pieces)})
    if key not in _FIT_CACHE:
        if len(_FIT_CACHE) >= _FIT_CACHE_SIZE:
            _FIT_CACHE.pop(next(iter(_FIT_CACHE)))
        _FIT_CACHE[key] = tuple(fit())
    return list(_FIT_CACHE[key])


def fit_capsules(vertices, count: int) -> list[Capsule]:
    """``count`` capsules whose union covers every vertex of an (N, 3) cloud (link frame, m), or
    of every cloud of a list of them (a body's geometries, :meth:`Robot.body_geometry_vertices`).

    The convex hull of the cloud is cut recursively into convex pieces by planes normal to a
    piece's principal axes (each cut chosen to minimise the union volume of the two pieces'
    capsules, the piece whose cut saves most cut first), and each piece gets :func:`fit_capsule`. For a list, the
    geometries grouped into ``count`` (then cut further) compete with that, by the union's volume.
    The union covers the whole hull of each piece (so every mesh face, not only every vertex):
    :func:`union_coverage_margin` ≤ 0 up to round-off. ``count = 1`` is :func:`fit_capsule` of all.
    Deterministic (no randomness); capsules in the order the parts were made.
    """
    pieces = _pieces(vertices)
    count = check_capsule_count(count)

    def fit():
        fits = None
        for fits in _greedy_fits(pieces, count):
            pass
        return fits

    return _cached(pieces, ("count", count), fit)


def fit_body_capsules(vertices, max_count: int = 3, min_saving: float = MIN_SAVING) -> list[Capsule]:
    """The capsules of a body with ``k`` chosen by the volume it saves: ``k + 1`` capsules
    (:func:`fit_capsules`) replace ``k`` only when the union's volume (:func:`union_volume`)
    drops by at least ``min_saving`` (a share, default :data:`MIN_SAVING`) of the ``k``-capsule
    volume; at most ``max_count``. Deterministic."""
    pieces = _pieces(vertices)
    max_count = check_capsule_count(max_count, "max_count")
    if isinstance(min_saving, bool) or not isinstance(min_saving, (int, float)) or not 0 < min_saving < 1:
        raise InputError(f"min_saving must be a share in (0, 1), got {min_saving!r}")

    def fit():
        chosen, volume = None, None
        try:
            for fits in _greedy_fits(pieces, max_count):
                new = union_volume(fits)
                if chosen is not None and new > (1.0 - min_saving) * volume:
                    break
                chosen, volume = fits, new
        except InputError:  # no further cut possible: keep what we have
            pass
        return chosen

    return _cached(pieces, ("max_count", max_count, float(min_saving)), fit)
