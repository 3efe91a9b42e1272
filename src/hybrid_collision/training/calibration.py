"""Conservative calibration of an approximator (paper §V-A).

The paper shifts the learned distance, d̃S = dS − d_off, by the smallest ``d_off`` for which no
colliding configuration of the calibration set is predicted free (margin ``"none"``). A finite
calibration set does not bound f between its samples, so :func:`calibrate_offset` adds a margin.
Write f for the fitted function, S for the collision surface.

**Search (with an oracle — the recommended way).** If ``‖∇f − ∇dS‖ < 1`` in the collision region,
f has no critical point there and its maximum over the closed collision set is reached on S. So
the offset is the maximum of f over S, found by :func:`search_surface_max`: pattern searches on S
(steps normal to ∇f, bisection back onto S with the exact collision check) started from the
samples whose first-order bound below exceeds the plain shift, from the highest samples, and from
a covering of S at 0.1 rad (features of f narrower than the sampling gaps leave no trace in the
samples); plateaus inside the collision region (see the interior term) get an unconstrained search
there. Offset = the highest value found + 2‖∇f‖·tolerance (the bisection tolerance). On
known-answer problems this lands ≤ 2e-4 rad above the true supremum, with 2–6·10⁴ oracle calls in
2-D (about 1.5·10⁵ coal calls, 30 s, on the Solo12 shoulder, whose surface samples are clustered).

**Tangent bound (no oracle).** Between surface samples f changes along S at the rate of its
tangential gradient ``∇f − (∇f·n) n``, so

    d_off = max( max_i f(q_i),  max_s f(s) + safety · (‖∇_t f(s)‖ · r_s + ‖∇f(s)‖ · tol_s / 2) )

over the colliding points q_i and the surface samples s, r_s = the gap from s to the nearest sample
in each tangent direction (:func:`tangent_gaps`; the k-th neighbour alone misleads at the end of a
chain of samples), tol_s = the bisection tolerance (a sample is within tol/2 of S). Normals: a
local PCA of the samples that ignores near-duplicates (:func:`pca_normals`). Conservative, but
several times the true need where the surface is sparsely sampled.

**Interior term.** The no-critical-point argument fails on a plateau (a clipped target): colliding
samples deeper than their spacing r_i (needs ``d_collide``) with ‖∇f‖ < 1/2 are charged
``f(q_i) + safety · r_i / 2`` (cheap: on a plateau f is far below the maximum).

``"isotropic"`` — ``max_i f(q_i) + safety · ‖∇f(q_i)‖ · r_i`` over all calibration points — needs no
surface structure but charges the full gradient (≈ 1) times the spacing.

None of these is a proof; the benchmark reports the false negatives left on dense held-out grids
and against exact surface points of known-answer problems.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np
from scipy.spatial import cKDTree

from hybrid_collision.approximators.base import Approximator
from hybrid_collision.errors import ConfigError, InputError
from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.jointspace.sampling import bisect_segments
from hybrid_collision.jointspace.signed_distance import local_pca, make_tree
from hybrid_collision.validation import as_finite_array, is_finite_real

MARGINS = ("auto", "tangent", "isotropic", "none")


@dataclass(frozen=True)
class Calibration:
    """Outcome of :func:`calibrate_offset` (radians for joint-space pairs)."""

    offset: float  # d_off applied: predict = raw − offset
    base_offset: float  # max raw over the calibration points (the paper's shift, no margin)
    margin: float  # offset − base_offset
    margin_kind: str
    safety: float
    n_points: int  # colliding calibration points (surface samples included)
    median_spacing: float  # median r (0 without margin)
    max_tangent_gradient: float  # max ‖∇_t f‖ over the surface samples (nan without surface)
    oracle_calls: int = 0  # collision checks spent by the active refinement

    def to_dict(self) -> dict:
        return asdict(self)


def _kth_neighbour_distance(tree: cKDTree, pts: np.ndarray, kth: int) -> np.ndarray:
    k = min(tree.n, kth + 5)
    if k < 2:
        return np.zeros(len(pts))
    dist, _ = tree.query(pts, k=k)
    dist = np.sort(np.where(dist[:, 1:] > 0, dist[:, 1:], np.inf), axis=1)  # skip coincident points
    out = dist[:, min(kth, dist.shape[1]) - 1]
    return np.where(np.isfinite(out), out, 0.0)


def local_spacing(q: np.ndarray, periodic, box, neighbours: int | None = None) -> np.ndarray:
    """Distance of every row of ``q`` (N, k) to its ``neighbours``-th nearest other row (default
    2k; coincident rows skipped), torus metric on periodic joints.

    Not the first neighbour: a bisection leaves a surface point and its colliding bracket end a
    tolerance apart, which says nothing about the gaps *between* bisections.
    """
    q = np.asarray(q, dtype=np.float64)
    kth = 2 * q.shape[1] if neighbours is None else int(neighbours)
    if kth < 1:
        raise InputError(f"neighbours must be ≥ 1, got {neighbours!r}")
    torus = JointBox.from_description(box, periodic)
    return _kth_neighbour_distance(make_tree(torus, q), torus.tree_coords(q), kth)


def pca_normals(surface: np.ndarray, periodic, box, tol=0.0, neighbours: int | None = None) -> np.ndarray:
    """Unit normals of a sampled surface (M, k) from a local PCA of its ``neighbours`` nearest
    samples (default 4k + 4): the direction of least spread. Neighbours closer than 3 × ``tol``
    (the bisection tolerance, scalar or per sample) are left out — near-duplicate samples only
    carry bisection noise and would turn the normal at random. Sign arbitrary."""
    s = np.asarray(surface, dtype=np.float64)
    nb = 4 * s.shape[1] + 4 if neighbours is None else int(neighbours)
    return local_pca(s, JointBox.from_description(box, periodic), nb, tol)[0]


def _cone_gaps(s, normal, torus, tol, queried: int, fallback: float, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gaps of ``rows`` from their ``queried`` nearest samples; second value: rows with an empty cone."""
    m, k = s.shape
    q = min(m, queried + 1)
    dist, idx = make_tree(torus, s).query(torus.tree_coords(s[rows]), k=q)
    dist, idx = np.asarray(dist).reshape(len(rows), q)[:, 1:], np.asarray(idx).reshape(len(rows), q)[:, 1:]
    delta = torus.difference(s[idx], s[rows][:, None, :])  # (R, Q, k)
    real = dist >= 3.0 * tol[rows][:, None]
    basis = np.linalg.svd(normal[rows][:, None, :])[2][:, 1:, :]  # (R, k-1, k) orthonormal complement of n
    proj = np.einsum("mqi,mji->mqj", delta, basis)  # (R, Q, k-1)
    if fallback > 0:
        far = np.full(len(rows), float(fallback))
    else:
        far = dist.max(axis=1) if dist.size else np.zeros(len(rows))
    gap = np.zeros(len(rows))
    empty = np.zeros(len(rows), dtype=bool)
    for sign in (1.0, -1.0):
        inside = (sign * proj >= 0.5 * dist[:, :, None]) & real[:, :, None]  # within 60° of ±e_j
        nearest = np.min(np.where(inside, dist[:, :, None], np.inf), axis=1)  # (R, k-1)
        empty |= ~np.all(np.isfinite(nearest), axis=1)
        nearest = np.where(np.isfinite(nearest), nearest, far[:, None])
        gap = np.maximum(gap, nearest.max(axis=1))
    return gap, empty


def tangent_gaps(surface: np.ndarray, normal: np.ndarray, periodic, box, neighbours: int = 24,
                 fallback: float = 0.0, tol=0.0) -> np.ndarray:
    """For every surface sample, the largest distance to the nearest other sample *in each
    tangent direction*: along ±e_j of an orthonormal tangent basis, the nearest sample inside the
    60° cone around that direction.

    The k-th nearest neighbour alone misleads at the end of a chain of samples (all neighbours
    behind it, the gap ahead): this measures the gap ahead. Cones are searched among the
    ``neighbours`` nearest samples, then among 16× as many for the samples with an empty cone; a
    cone still empty is charged ``fallback``, and no gap exceeds it (calibrate_offset passes the
    spacing of the random colliding samples: the resolution at which the collision region is
    sampled anyway); without a fallback, the farthest queried sample. Neighbours closer than 3 × ``tol`` (near-duplicates:
    bisection noise) do not count.
    """
    s = np.asarray(surface, dtype=np.float64)
    m, k = s.shape
    if k < 2 or m < 2:
        return np.zeros(m)
    torus = JointBox.from_description(box, periodic)
    tol = np.broadcast_to(np.asarray(tol, dtype=np.float64), (m,))
    rows = np.arange(m)
    gap, empty = _cone_gaps(s, normal, torus, tol, neighbours, fallback, rows)
    if empty.any() and m - 1 > neighbours:
        again = rows[empty]
        gap[again], _ = _cone_gaps(s, normal, torus, tol, 16 * neighbours, fallback, again)
    return np.minimum(gap, fallback) if fallback > 0 else gap


def _tangent_terms(approx, surface, normal, torus, spacing, k, fallback=0.0, tol=0.0):
    """Per surface sample: f(s), ‖∇_t f(s)‖, r_s (tangent gap), ‖∇f(s)‖."""
    raw = approx.predict_raw(surface)
    g = approx.gradient(surface)
    g_t = g - np.sum(g * normal, axis=-1, keepdims=True) * normal
    tangent = np.linalg.norm(g_t, axis=-1)
    if spacing is not None:
        r = np.full(len(surface), float(spacing))
    else:
        r = tangent_gaps(surface, normal, torus.periodic, np.stack([torus.lower, torus.upper], 1),
                         fallback=fallback, tol=tol)
    return raw, tangent, r, np.linalg.norm(g, axis=-1)


def _surface_bound(raw, tangent, r, grad, tol, safety):
    """f(s) + safety (‖∇_t f‖ r_s + ‖∇f‖ tol_s / 2): the gap to the next sample along S, and the
    bisection tolerance across it (a midpoint is within tol/2 of S)."""
    return raw + safety * (tangent * r + 0.5 * grad * tol)


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`search_surface_max`."""

    value: float  # highest f found at a colliding configuration within ``tolerance`` of S
    point: np.ndarray  # that configuration (k,)
    gradient_norm: float  # ‖∇f‖ there
    oracle_calls: int
    colliding: np.ndarray  # every colliding bracket end found (P, k)


def thin(points: np.ndarray, spacing: float, periodic, box, order: np.ndarray | None = None) -> np.ndarray:
    """Indices of a subset of ``points`` with no two closer than ``spacing`` and every point within
    ``spacing`` of the subset (greedy, in ``order``, default as given)."""
    torus = JointBox.from_description(box, periodic)
    raw = np.asarray(points, dtype=np.float64)
    pts, tree = torus.tree_coords(raw), make_tree(torus, raw)
    taken = np.zeros(len(pts), dtype=bool)
    covered = np.zeros(len(pts), dtype=bool)
    for i in range(len(pts)) if order is None else order:
        if covered[i]:
            continue
        taken[i] = True
        covered[tree.query_ball_point(pts[i], spacing)] = True
    return np.flatnonzero(taken)


def search_surface_max(
    approx: Approximator,
    seeds: np.ndarray,
    radius: np.ndarray,
    oracle,
    *,
    children: int = 4,
    iterations: int = 40,
    tolerance: float = 1e-4,
    seed: int = 0,
    on_surface: bool = True,
    seed_normals=None,
) -> SearchResult:
    """Local maximisation of the fitted f over the collision surface S, with the exact oracle.

    From every seed (a surface sample) a pattern search: ``children`` random steps of length
    ``radius`` in the plane normal to ∇f, each projected back onto S by bisection along ∇f to
    ``tolerance`` (the colliding end is kept and f evaluated there); a seed moves to its best child
    when that is higher, else its radius halves; it stops below ``tolerance``, or once
    f + 2 × radius × G cannot reach the best value found, G = 1.5 × the largest tangential gradient
    over the seeds (normals ``seed_normals``, default ∇f) — full gradient off the surface. Batched.
    ``on_surface=False``: the same search inside the collision region (steps in every direction,
    kept when the oracle says colliding; no bisection) — for plateaus of f.
    """
    fm = approx._require_fitted()
    k = fm.n_dims
    torus = JointBox.from_description(fm.box, fm.periodic)
    rng = np.random.default_rng(seed)
    p = torus.wrap(np.asarray(seeds, dtype=np.float64).reshape(-1, k))
    rho = np.asarray(radius, dtype=np.float64).reshape(-1).copy()
    fp = approx.predict_raw(p)
    calls = 0
    found = [np.zeros((0, k))]
    # prune a seed once it cannot beat the best value: f changes by at most ~‖∇f‖ per unit length,
    # and a search explores about twice its radius
    g = approx.gradient(p) if len(p) else np.zeros((0, k))
    if on_surface and k > 1 and len(p):
        # along S only the tangential part of ∇f acts; normals from ∇f itself at the seeds
        n = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-300)
        ns = np.asarray(seed_normals, dtype=np.float64) if seed_normals is not None else n
        g = g - np.sum(g * ns, axis=-1, keepdims=True) * ns
        g_max = 1.5 * float(np.max(np.linalg.norm(g, axis=-1)))
    else:
        g_max = float(np.max(np.linalg.norm(g, axis=-1))) if len(p) else 0.0
    for _ in range(iterations):
        active = np.flatnonzero((rho >= tolerance) & (fp + 2.0 * rho * g_max >= fp.max()))
        if active.size == 0:
            break
        parent = np.repeat(active, children)
        step = rng.standard_normal((len(parent), k))
        if k > 1 and on_surface:
            g = approx.gradient(p[parent])
            n = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-300)
            step -= np.sum(step * n, axis=-1, keepdims=True) * n
        step /= np.maximum(np.linalg.norm(step, axis=-1, keepdims=True), 1e-300)
        centre = p[parent] + rho[parent, None] * step
        improved = np.zeros(len(p), dtype=bool)
        if on_surface:
            g = approx.gradient(centre)
            n = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-300)
            h = np.maximum(rho[parent], 10 * tolerance)[:, None]
            a, b = centre + h * n, centre - h * n  # ∇f points to free space: a should be free, b colliding
        else:
            a = b = centre
        keep = np.ones(len(parent), dtype=bool)
        if (~torus.periodic).any():
            lo, hi = torus.lower, torus.upper
            for x in (a, b):
                keep &= np.all((x >= lo) | torus.periodic, axis=1) & np.all((x <= hi) | torus.periodic, axis=1)
        idx = np.flatnonzero(keep)
        if idx.size and on_surface:
            ca = np.asarray(oracle(torus.wrap(a[idx])), dtype=bool)
            cb = np.asarray(oracle(torus.wrap(b[idx])), dtype=bool)
            calls += 2 * idx.size
            cross = ca != cb
            idx = idx[cross]
            free = np.where(ca[cross, None], b[idx], a[idx])
            coll = np.where(ca[cross, None], a[idx], b[idx])
            found_brackets = bisect_segments(oracle, torus, coll, free, tolerance)
            coll = found_brackets.inside
            calls += found_brackets.checks
        elif idx.size:
            inside = np.asarray(oracle(torus.wrap(centre[idx])), dtype=bool)
            calls += idx.size
            idx = idx[inside]
            coll = centre[idx]
        if idx.size:
            coll = torus.wrap(coll)
            found.append(coll)
            fc = approx.predict_raw(coll)
            order = np.lexsort((-fc, parent[idx]))  # best child first within each parent
            par, first = np.unique(parent[idx][order], return_index=True)
            best = order[first]
            better = fc[best] > fp[par]
            p[par[better]] = coll[best[better]]
            fp[par[better]] = fc[best[better]]
            improved[par[better]] = True
        shrink = np.zeros(len(p), dtype=bool)
        shrink[active] = True
        shrink &= ~improved
        rho[shrink] *= 0.5
    i = int(np.argmax(fp))
    return SearchResult(
        value=float(fp[i]),
        point=p[i].copy(),
        gradient_norm=float(np.linalg.norm(approx.gradient(p[i]))),
        oracle_calls=int(calls),
        colliding=np.vstack(found),
    )


def calibrate_offset(
    approx: Approximator,
    q_collide,
    *,
    d_collide=None,
    surface=None,
    surface_normal=None,
    margin: str = "auto",
    safety: float = 1.0,
    spacing: float | None = None,
    surface_tolerance: float = 0.0,
    oracle=None,
    search_seeds: int = 32,
    max_search_seeds: int = 128,
    max_search_radius: float = 0.1,
    tolerance: float = 1e-4,
    search_children: int = 4,
    search_iterations: int = 40,
    seed: int = 0,
    apply: bool = True,
) -> Calibration:
    """Conservative offset of ``approx`` (see module doc) and set ``approx.offset`` if ``apply``.

    q_collide: colliding configurations (N, k): colliding training points, the colliding end of
        every bisection bracket (and, if no ``surface`` is given, the surface points).
    d_collide: their dS (N,), optional: enables the interior term of the tangent margin.
    surface: surface samples (M, k), counted as colliding (they are within the bisection tolerance
        of S); needed by the ``"tangent"`` margin. surface_normal: their unit normals (M, k).
    margin: ``"auto"`` (= tangent with a surface, isotropic without), ``"tangent"``,
        ``"isotropic"`` or ``"none"`` (the paper's plain shift).
    spacing: one r for every point instead of the neighbour distances.
    surface_tolerance: the bisection tolerance the surface samples were found with (rad): S is
        within tolerance/2 of each, which the tangent margin charges.
    oracle: exact collision check ``q (N, k) → bool (N,)``. With it, the margin is replaced by a
        *search* (:func:`search_surface_max`, bisection to ``tolerance``, seeded by ``seed``) from
        every sample whose first-order bound exceeds the plain shift (at most
        ``max_search_seeds``, loosest first), the ``search_seeds`` highest samples, and a covering
        of S at ``max_search_radius`` spacing; the offset is the highest value found
        + 2 ‖∇f‖ · tolerance, never below the plain shift. search_children, search_iterations:
        the search's budget (``children``, ``iterations`` of :func:`search_surface_max`).
    See :class:`CalibrationSettings` for these settings as one validated table. Made of the
    strategies below: the inputs and the terms they share, computed once (:class:`CalibrationProblem`),
    one bound (:data:`BOUNDS`: :class:`PlainShift`, :class:`IsotropicBound`, :class:`TangentBound`),
    then, with an oracle, :class:`SurfaceSearch`.
    """
    fm = approx._require_fitted()
    k = fm.n_dims
    q = as_finite_array(q_collide, "q_collide", k).reshape(-1, k)
    s = None if surface is None else as_finite_array(surface, "surface", k).reshape(-1, k)
    if len(q) == 0 and (s is None or len(s) == 0):
        raise InputError("q_collide is empty: calibration needs the colliding configurations of the dataset")
    if margin not in MARGINS:
        raise InputError(f"margin must be one of {MARGINS}, got {margin!r}")
    if margin == "auto":
        margin = "tangent" if s is not None and len(s) > 0 else "isotropic"
    if margin == "tangent" and (s is None or len(s) == 0):
        raise InputError("margin='tangent' needs the surface samples (surface=...)")
    if not (is_finite_real(safety) and safety >= 0):
        raise InputError(f"safety must be a finite number ≥ 0, got {safety!r}")
    if not (is_finite_real(surface_tolerance) and surface_tolerance >= 0):
        raise InputError(f"surface_tolerance must be a finite number ≥ 0 (rad), got {surface_tolerance!r}")
    if spacing is not None and not (is_finite_real(spacing) and spacing >= 0):
        raise InputError(f"spacing must be a finite number ≥ 0 (radians), got {spacing!r}")
    if oracle is not None and not callable(oracle):
        raise InputError(f"oracle must be a function q (N, k) → bool (N,), got {type(oracle).__name__}")
    if d_collide is not None:
        d_collide = as_finite_array(d_collide, "d_collide").reshape(-1)
        if d_collide.shape != (len(q),):
            raise InputError(f"d_collide must have one dS per row of q_collide ({len(q)}), got {d_collide.shape}")

    problem = _calibration_problem(approx, q, s, surface_normal, d_collide, safety, spacing, surface_tolerance,
                                   margin == "tangent")
    offset, r = BOUNDS[margin].offset(problem)
    calls, n_points = 0, len(problem.points)
    if oracle is not None and search_seeds > 0 and margin != "none" and problem.surface is not None:
        search = SurfaceSearch(search_seeds, max_search_seeds, max_search_radius, tolerance, search_children,
                               search_iterations, seed)
        offset, calls, found = search.offset(problem, oracle)
        n_points += found
        margin = margin + "+search"
    if apply:
        approx.offset = offset
    return Calibration(
        offset=offset,
        base_offset=problem.base,
        margin=offset - problem.base,
        margin_kind=margin,
        safety=float(safety),
        n_points=int(n_points),
        median_spacing=float(np.median(r)) if margin != "none" else 0.0,
        max_tangent_gradient=float(problem.tangent.max()) if problem.surface is not None else float("nan"),
        oracle_calls=int(calls),
    )


# ----------------------------------------------------------------------------------------------
# the strategies of calibrate_offset: one bound (plain shift, isotropic, tangent), then the search


@dataclass
class CalibrationProblem:
    """A fit and its calibration points, with the terms the strategies read, each computed once:
    f at the colliding points and surface samples, and at the samples its tangential and full
    gradients, tangent gaps and bisection tolerances; the interior term's deep flat samples."""

    approx: Approximator
    torus: JointBox
    q: np.ndarray  # colliding configurations (N, k)
    points: np.ndarray  # q, then the surface samples
    raw: np.ndarray  # f at points
    base: float  # max raw: the paper's plain shift
    safety: float
    spacing: float | None
    surface: np.ndarray | None = None  # (M, k), None without samples
    normal: np.ndarray | None = None
    tol_s: np.ndarray | None = None
    raw_s: np.ndarray | None = None
    tangent: np.ndarray | None = None  # ‖∇_t f(s)‖
    r_s: np.ndarray | None = None  # tangent gaps
    grad_s: np.ndarray | None = None  # ‖∇f(s)‖
    inner: np.ndarray | None = None  # f at q (−inf without colliding points)
    flat: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # deep samples on a plateau
    r_q: np.ndarray | None = None  # spacing of q (the interior term)


def _calibration_problem(approx, q, s, surface_normal, d_collide, safety, spacing, surface_tolerance,
                         interior: bool) -> CalibrationProblem:
    fm = approx.features_
    k = fm.n_dims
    torus = JointBox.from_description(fm.box, fm.periodic)
    pts = q if s is None else np.vstack([q, s])
    raw = approx.predict_raw(pts)
    problem = CalibrationProblem(approx, torus, q, pts, raw, float(raw.max()), float(safety), spacing)
    if s is None or len(s) == 0:
        return problem
    tol_s = np.full(len(s), float(surface_tolerance))
    if surface_normal is None:
        normal = pca_normals(s, fm.periodic, fm.box, tol_s) if k > 1 else np.ones((len(s), 1))
    else:
        normal = as_finite_array(surface_normal, "surface_normal", k).reshape(-1, k)
        if normal.shape != s.shape:
            raise InputError(f"surface_normal must have the shape of surface {s.shape}, got {normal.shape}")
        normal = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-300)
    # an empty tangent cone is charged at least the resolution of the colliding samples
    fallback = float(np.median(local_spacing(q, fm.periodic, fm.box))) if len(q) > 2 * k else 0.0
    raw_s, tangent, r_s, grad_s = _tangent_terms(approx, s, normal, torus, spacing, k, fallback, tol_s)
    inner = approx.predict_raw(q) if len(q) else np.full(1, -np.inf)
    flat = np.zeros(0, dtype=np.int64)
    r_q = np.zeros(len(q))
    if interior and d_collide is not None and len(q) > 1:
        r_q = np.full(len(q), float(spacing)) if spacing is not None else local_spacing(q, fm.periodic, fm.box)
        deep = np.flatnonzero(np.abs(d_collide) > r_q)
        flat = deep[np.linalg.norm(approx.gradient(q[deep]), axis=-1) < 0.5]
    problem.surface, problem.normal, problem.tol_s = s, normal, tol_s
    problem.raw_s, problem.tangent, problem.r_s, problem.grad_s = raw_s, tangent, r_s, grad_s
    problem.inner, problem.flat, problem.r_q = inner, flat, r_q
    return problem


class PlainShift:
    """The paper's shift (margin ``"none"``): the largest f over the colliding points and samples."""

    def offset(self, problem: CalibrationProblem) -> tuple[float, np.ndarray]:
        """(offset, the spacings it charged: none)."""
        return problem.base, np.zeros(1)


class IsotropicBound:
    """``max_i f(q_i) + safety · ‖∇f(q_i)‖ · r_i`` over all calibration points (module doc)."""

    def offset(self, problem: CalibrationProblem) -> tuple[float, np.ndarray]:
        fm = problem.approx.features_
        pts = problem.points
        r = (np.full(len(pts), float(problem.spacing)) if problem.spacing is not None
             else local_spacing(pts, fm.periodic, fm.box))
        gradient = np.linalg.norm(problem.approx.gradient(pts), axis=-1)
        return float(np.max(problem.raw + problem.safety * gradient * r)), r


class TangentBound:
    """The first-order bound along S from the surface samples, and the interior term (module doc)."""

    def offset(self, problem: CalibrationProblem) -> tuple[float, np.ndarray]:
        p = problem
        charged = p.inner.copy()
        charged[p.flat] += p.safety * 0.5 * p.r_q[p.flat]
        bound = _surface_bound(p.raw_s, p.tangent, p.r_s, p.grad_s, p.tol_s, p.safety)
        return float(max(charged.max(), bound.max())), p.r_s


#: The bound of each ``margin`` (``"auto"`` is resolved to tangent or isotropic before).
BOUNDS = {"none": PlainShift(), "isotropic": IsotropicBound(), "tangent": TangentBound()}


@dataclass(frozen=True)
class SurfaceSearch:
    """The maximum of f over S found with the exact oracle (:func:`search_surface_max`): seeded at
    every sample whose first-order bound exceeds the plain shift (at most ``max_seeds``, loosest
    first), the ``seeds`` highest samples and a covering of S at ``max_radius``; the plateaus of the
    interior term searched inside the collision region where their charge could matter."""

    seeds: int = 32
    max_seeds: int = 128
    max_radius: float = 0.1
    tolerance: float = 1e-4
    children: int = 4
    iterations: int = 40
    seed: int = 0

    def offset(self, problem: CalibrationProblem, oracle) -> tuple[float, int, int]:
        """(offset, oracle calls, colliding points found)."""
        p, approx = problem, problem.approx
        fm = approx.features_
        s, base = p.surface, p.base
        # seeds: every sample whose first-order bound exceeds the plain shift (a higher value
        # may hide there), the highest samples, and a covering of S
        bound_s = _surface_bound(p.raw_s, p.tangent, p.r_s, p.grad_s, p.tol_s, 1.0)
        loose = np.flatnonzero(bound_s > base)
        loose = loose[np.argsort(bound_s[loose])[::-1][:self.max_seeds]]
        pick = np.unique(np.concatenate([loose, np.argsort(p.raw_s)[::-1][:self.seeds]]))
        radius = np.clip(p.r_s[pick], 4 * self.tolerance, self.max_radius)
        # features of f narrower than the sampling gaps leave no first-order trace in the samples
        cover = thin(s, self.max_radius, fm.periodic, fm.box, order=np.argsort(p.raw_s)[::-1])
        cover = np.setdiff1d(cover, pick)
        pick = np.concatenate([pick, cover])
        radius = np.concatenate([radius, np.full(len(cover), self.max_radius)])
        found = search_surface_max(approx, s[pick], radius, oracle, tolerance=self.tolerance, seed=self.seed,
                                   seed_normals=p.normal[pick], children=self.children, iterations=self.iterations)
        calls = found.oracle_calls
        # the colliding end is within `tolerance` of S; a point of S next to it may be higher by
        # ‖∇f‖ · tolerance — charged twice
        offset = max(found.value, base) + 2.0 * found.gradient_norm * self.tolerance
        # plateaus inside the collision region: search there too where the charge could matter
        hot = p.flat[p.inner[p.flat] + 0.5 * p.r_q[p.flat] > offset]
        if hot.size:
            deep_found = search_surface_max(approx, p.q[hot], p.r_q[hot], oracle, tolerance=self.tolerance,
                                            seed=self.seed + 1, on_surface=False, children=self.children,
                                            iterations=self.iterations)
            calls += deep_found.oracle_calls
            offset = max(offset, deep_found.value + deep_found.gradient_norm * self.tolerance)
        return float(max(offset, p.inner.max())), int(calls), len(found.colliding)


@dataclass(frozen=True)
class CalibrationSettings:
    """The user-facing settings of :func:`calibrate_offset` (defaults = its own), plus ``search``.

    The one parser of calibration options: the ``calibration`` argument of
    :func:`~hybrid_collision.training.pipeline.fit_dataset` (and so ``train_pair``,
    ``train_file``), the ``calibration = {...}`` table inside a config pair's ``approximator``, and
    the ``--calibration-*`` flags of ``hybrid-collision train`` all go through
    :meth:`from_dict`. ``help`` metadata is the flag's help text.
    """

    margin: str = field(default="auto", metadata={"help": "margin without an oracle: " + ", ".join(MARGINS)})
    safety: float = field(default=1.0, metadata={"help": "factor on the first-order margins (≥ 0)"})
    spacing: float | None = field(default=None, metadata={"help": "one sample spacing r (rad) for every point "
                                                                  "instead of the neighbour gaps"})
    search: bool = field(default=True, metadata={"help": "search the fit's maximum over the collision surface "
                                                         "with the exact oracle (when one is available)"})
    search_seeds: int = field(default=32, metadata={"help": "search: the highest surface samples seeded"})
    max_search_seeds: int = field(default=128, metadata={"help": "search: at most this many loose-bound seeds"})
    max_search_radius: float = field(default=0.1, metadata={"help": "search: largest step and covering "
                                                                    "spacing (rad)"})
    tolerance: float = field(default=1e-4, metadata={"help": "search: bisection tolerance onto the surface (rad)"})
    search_children: int = field(default=4, metadata={"help": "search: random steps per seed and iteration"})
    search_iterations: int = field(default=40, metadata={"help": "search: iterations of the pattern search"})

    def __post_init__(self):
        if self.margin not in MARGINS:
            raise ConfigError(f"margin must be one of {', '.join(MARGINS)}, got {self.margin!r}")
        if not isinstance(self.search, bool):
            raise ConfigError(f"search must be true or false, got {self.search!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("margin", "search") or (f.name == "spacing" and value is None):
                continue
            kind = int if f.type == "int" else float
            ok = is_finite_real(value) and (value == int(value) if kind is int else True)
            positive = f.name not in ("safety", "spacing", "search_seeds", "max_search_seeds")
            if not ok or value < 0 or (positive and value <= 0):
                need = ("an integer" if kind is int else "a number") + (" > 0" if positive else " ≥ 0")
                raise ConfigError(f"{f.name} must be {need}, got {value!r}")
            object.__setattr__(self, f.name, kind(value))

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, value=None, where: str = "calibration") -> "CalibrationSettings":
        """Settings from ``None``, a dict or a :class:`CalibrationSettings`; an unknown key is a
        :class:`~hybrid_collision.errors.ConfigError` naming it and listing the valid ones."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table of settings ({', '.join(cls.keys())}), "
                              f"got {type(value).__name__}")
        unknown = sorted(set(value) - set(cls.keys()))
        if unknown:
            raise ConfigError(f"{where} has unknown setting(s) {', '.join(map(repr, unknown))}; "
                              f"valid: {', '.join(cls.keys())}")
        try:
            return cls(**value)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    def to_dict(self) -> dict:
        return asdict(self)

    def offset_kwargs(self) -> dict:
        """Keyword arguments of :func:`calibrate_offset` (everything but ``search``)."""
        return {k: v for k, v in asdict(self).items() if k != "search"}


def count_false_negatives(approx: Approximator, q_collide) -> int:
    """Colliding configurations the (calibrated) approximator predicts free (d̃ > 0)."""
    return int(np.count_nonzero(approx.predict(q_collide) > 0.0))
