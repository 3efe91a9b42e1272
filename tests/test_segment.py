"""Segment closest points and capsule distance: vs coal, vs a brute-force oracle, properties."""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import coal
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hybrid_collision.capsules import (
    capsule_distance,
    closest_parameters,
    contact_normal,
    segment_closest_points,
)
from hybrid_collision.codegen.casadi_ops import CasadiOps
from hybrid_collision.errors import InputError

# --------------------------------------------------------------------------- independent oracle


def _project(p, q0, q1):
    """Parameter of the closest point of segment [q0, q1] to p (plain projection, clamped)."""
    d = q1 - q0
    dd = np.sum(d * d, axis=-1)
    u = np.sum((p - q0) * d, axis=-1) / np.where(dd > 0, dd, 1.0)
    return np.clip(np.where(dd > 0, u, 0.0), 0.0, 1.0)


def oracle_distance(a0, a1, b0, b1):
    """Exact segment distance by enumeration: the minimum of a convex quadratic on [0,1]² is the
    interior stationary point (if inside) or the best of the four edges' clamped 1-D minima."""
    d1, d2 = a1 - a0, b1 - b0
    cands = []
    for s_fix, p in ((0.0, a0), (1.0, a1)):  # edges s = 0, s = 1
        t = _project(p, b0, b1)
        cands.append(np.linalg.norm(p - (b0 + t[..., None] * d2), axis=-1))
    for t_fix, p in ((0.0, b0), (1.0, b1)):  # edges t = 0, t = 1
        s = _project(p, a0, a1)
        cands.append(np.linalg.norm(p - (a0 + s[..., None] * d1), axis=-1))
    # interior: [d1·d1, −d1·d2; −d1·d2, d2·d2] [s; t] = [−d1·r; d2·r]
    r = a0 - b0
    m = np.stack(
        [
            np.stack([np.sum(d1 * d1, -1), -np.sum(d1 * d2, -1)], -1),
            np.stack([-np.sum(d1 * d2, -1), np.sum(d2 * d2, -1)], -1),
        ],
        -2,
    )
    rhs = np.stack([-np.sum(d1 * r, -1), np.sum(d2 * r, -1)], -1)
    with np.errstate(all="ignore"):
        det = np.linalg.det(m)
    scale = np.sum(d1 * d1, -1) * np.sum(d2 * d2, -1)
    ok = np.abs(det) > 1e-6 * np.maximum(scale, 1e-300)
    m_safe = np.where(ok[..., None, None], m, np.eye(2))
    st_ = np.linalg.solve(m_safe, rhs[..., None])[..., 0]
    inside = ok & np.all((st_ >= 0) & (st_ <= 1), axis=-1)
    pa = a0 + st_[..., :1] * d1
    pb = b0 + st_[..., 1:] * d2
    cands.append(np.where(inside, np.linalg.norm(pa - pb, axis=-1), np.inf))
    return np.min(np.stack(cands, -1), axis=-1)


def exact_distance(a0, a1, b0, b1) -> float:
    """Exact (rational arithmetic) segment distance of one pair, correctly rounded at the end:
    the same enumeration as :func:`oracle_distance` with no rounding anywhere before the sqrt."""
    a0, a1, b0, b1 = ([Fraction(float(c)) for c in x] for x in (a0, a1, b0, b1))
    sub = lambda x, y: [p - q for p, q in zip(x, y)]  # noqa: E731
    dot = lambda x, y: sum(p * q for p, q in zip(x, y))  # noqa: E731
    d1, d2, r = sub(a1, a0), sub(b1, b0), sub(a0, b0)
    a, e, b, c, f = dot(d1, d1), dot(d2, d2), dot(d1, d2), dot(d1, r), dot(d2, r)

    def sq(s, t):  # ‖r + s d1 − t d2‖²
        v = [ri + s * x - t * y for ri, x, y in zip(r, d1, d2)]
        return dot(v, v)

    def clamp(x):
        return min(max(x, Fraction(0)), Fraction(1))

    cands = []
    for s in (Fraction(0), Fraction(1)):
        cands.append(sq(s, clamp((b * s + f) / e) if e else Fraction(0)))
    for t in (Fraction(0), Fraction(1)):
        cands.append(sq(clamp((b * t - c) / a) if a else Fraction(0), t))
    det = a * e - b * b
    if det:
        s, t = (b * f - c * e) / det, (a * f - b * c) / det
        if 0 <= s <= 1 and 0 <= t <= 1:
            cands.append(sq(s, t))
    return math.sqrt(float(min(cands)))


# --------------------------------------------------------------------------- random pose pairs


def _pose_pairs(seed: int, n: int):
    """n capsule pairs as coal poses (rotation, centre, length, radius), in degenerate families."""
    rng = np.random.default_rng(seed)
    R1 = Rotation.random(n, random_state=seed).as_matrix()
    R2 = Rotation.random(n, random_state=seed + 1).as_matrix()
    c1 = rng.uniform(-0.2, 0.2, (n, 3))
    c2 = rng.uniform(-0.2, 0.2, (n, 3))
    l1 = rng.uniform(0.0, 0.4, n)
    l2 = rng.uniform(0.0, 0.4, n)
    r1 = rng.uniform(0.0, 0.08, n)
    r2 = rng.uniform(0.0, 0.08, n)
    family = np.arange(n) % 10
    # 1: parallel (same rotation), 2: antiparallel, 3: collinear (offset along the axis)
    R2[family == 1] = R1[family == 1]
    flip = np.diag([1.0, -1.0, -1.0])
    R2[family == 2] = R1[family == 2] @ flip
    k = family == 3
    R2[k] = R1[k]
    c2[k] = c1[k] + rng.uniform(-0.5, 0.5, k.sum())[:, None] * R1[k][:, :, 2]
    # 4: intersecting segments (a point of A coincides with a point of B)
    k = family == 4
    s = rng.uniform(-0.5, 0.5, k.sum())[:, None]
    t = rng.uniform(-0.5, 0.5, k.sum())[:, None]
    c2[k] = c1[k] + s * l1[k, None] * R1[k][:, :, 2] - t * l2[k, None] * R2[k][:, :, 2]
    # 5: zero-length A, 6: zero-length both, 7: tiny lengths (~1e-12)
    l1[family == 5] = 0.0
    l1[family == 6] = 0.0
    l2[family == 6] = 0.0
    l1[family == 7] = 1e-12
    l2[family == 7] = rng.choice([0.0, 1e-12, 0.3], (family == 7).sum())
    # 8: touching/close: push B to almost touch (small |d|) along a random direction
    k = family == 8
    c2[k] = c1[k] + rng.normal(0, 0.02, (k.sum(), 3))
    return R1, c1, l1, r1, R2, c2, l2, r2, family


def _endpoints(R, c, length):
    half = 0.5 * length[:, None] * R[:, :, 2]
    return c - half, c + half


def _coal(R1, c1, l1, r1, R2, c2, l2, r2):
    n = len(l1)
    dist = np.empty(n)
    p1 = np.empty((n, 3))
    p2 = np.empty((n, 3))
    req = coal.DistanceRequest()
    for i in range(n):
        res = coal.DistanceResult()
        dist[i] = coal.distance(
            coal.Capsule(r1[i], l1[i]),
            coal.Transform3s(R1[i], c1[i]),
            coal.Capsule(r2[i], l2[i]),
            coal.Transform3s(R2[i], c2[i]),
            req,
            res,
        )
        p1[i] = res.getNearestPoint1()
        p2[i] = res.getNearestPoint2()
    return dist, p1, p2


@pytest.fixture(scope="module")
def pairs():
    R1, c1, l1, r1, R2, c2, l2, r2, family = _pose_pairs(seed=7, n=20_000)
    a0, a1 = _endpoints(R1, c1, l1)
    b0, b1 = _endpoints(R2, c2, l2)
    ours = capsule_distance(a0, a1, r1, b0, b1, r2)
    ref = _coal(R1, c1, l1, r1, R2, c2, l2, r2)
    return dict(a0=a0, a1=a1, b0=b0, b1=b1, ra=r1, rb=r2, family=family, ours=ours, coal=ref)


def test_distance_matches_coal(pairs):
    ours, (cd, _, _) = pairs["ours"], pairs["coal"]
    fam = pairs["family"]
    assert np.all(np.isfinite(ours.distance))
    err = np.abs(ours.distance - cd)
    for f in range(10):  # every degenerate family agrees, separated or penetrating
        assert err[fam == f].max() < 1e-9, f"family {f}: max |d - coal| = {err[fam == f].max():.3g}"
    assert (ours.distance > 0).sum() > 2000 and (ours.distance < 0).sum() > 2000


def test_distance_matches_oracle(pairs):
    seg = oracle_distance(pairs["a0"], pairs["a1"], pairs["b0"], pairs["b1"])
    np.testing.assert_allclose(pairs["ours"].segment_distance, seg, rtol=0, atol=1e-12)
    # coal's penetration depth equals the analytic one: ra + rb − segment distance
    pen = pairs["coal"][0] < 0
    np.testing.assert_allclose(
        pairs["coal"][0][pen], (seg - pairs["ra"] - pairs["rb"])[pen], rtol=0, atol=1e-9
    )


def test_witness_points_match_coal_where_unique(pairs):
    ours, (_, p1, p2) = pairs["ours"], pairs["coal"]
    d1 = pairs["a1"] - pairs["a0"]
    d2 = pairs["b1"] - pairs["b0"]
    sin2 = np.sum(np.cross(d1, d2) ** 2, -1) / np.maximum(
        np.sum(d1 * d1, -1) * np.sum(d2 * d2, -1), 1e-300
    )
    long_enough = (np.linalg.norm(d1, axis=-1) > 1e-3) & (np.linalg.norm(d2, axis=-1) > 1e-3)
    point_like = (np.linalg.norm(d1, axis=-1) == 0) | (np.linalg.norm(d2, axis=-1) == 0)
    unique = ((long_enough & (sin2 > 1e-4)) | point_like) & (ours.segment_distance > 1e-6)
    assert unique.sum() > 10_000
    np.testing.assert_allclose(ours.point_a[unique], p1[unique], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.point_b[unique], p2[unique], rtol=0, atol=1e-9)


def test_capsule_witness_geometry(pairs):
    o = pairs["ours"]
    assert np.all(np.isfinite(o.normal)) and np.all(np.isfinite(o.point_a))
    np.testing.assert_allclose(np.linalg.norm(o.normal, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(o.point_b - o.point_a, o.distance[:, None] * o.normal, atol=1e-12)
    assert np.all((o.s >= 0) & (o.s <= 1) & (o.t >= 0) & (o.t <= 1))


def test_normal_is_direction_of_growth_when_b_moves():
    """Finite differences: moving B by eps·u changes d by eps·n·u, also when penetrating."""
    R1, c1, l1, r1, R2, c2, l2, r2, fam = _pose_pairs(seed=3, n=4000)
    keep = (fam == 0) | (fam == 8)
    a0, a1 = _endpoints(R1[keep], c1[keep], l1[keep])
    b0, b1 = _endpoints(R2[keep], c2[keep], l2[keep])
    ra, rb = r1[keep], r2[keep]
    out = capsule_distance(a0, a1, ra, b0, b1, rb)
    ok = out.segment_distance > 1e-3
    u = np.random.default_rng(0).normal(size=b0.shape)
    eps = 1e-7
    plus = capsule_distance(a0, a1, ra, b0 + eps * u, b1 + eps * u, rb).distance
    minus = capsule_distance(a0, a1, ra, b0 - eps * u, b1 - eps * u, rb).distance
    fd = (plus - minus) / (2 * eps)
    np.testing.assert_allclose(fd[ok], np.sum(out.normal * u, -1)[ok], atol=1e-6)
    assert (out.distance[ok] < 0).sum() > 50  # penetrating pairs are part of the check
    # moving A the same way changes d by −n·u
    plus_a = capsule_distance(a0 + eps * u, a1 + eps * u, ra, b0, b1, rb).distance
    minus_a = capsule_distance(a0 - eps * u, a1 - eps * u, ra, b0, b1, rb).distance
    fd_a = (plus_a - minus_a) / (2 * eps)
    np.testing.assert_allclose(fd_a[ok], -np.sum(out.normal * u, -1)[ok], atol=1e-6)


# --------------------------------------------------------------------------- degenerate cases


def test_crossing_segments_normal_is_cross_product():
    out = capsule_distance([-1, 0, 0], [1, 0, 0], 0.1, [0, -1, 0], [0, 1, 0], 0.2)
    assert out.segment_distance == 0
    assert out.distance == pytest.approx(-0.3, abs=1e-15)
    np.testing.assert_allclose(out.normal, [0, 0, 1], atol=1e-15)  # x̂ × ŷ
    np.testing.assert_allclose(out.point_a, [0, 0, 0.1], atol=1e-15)
    np.testing.assert_allclose(out.point_b, [0, 0, -0.2], atol=1e-15)


@pytest.mark.parametrize(
    "a0,a1,b0,b1",
    [
        ([0, 0, 0], [0, 0, 1], [0, 0, 0.5], [0, 0, 2]),  # collinear overlapping
        ([0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 0]),  # identical, reversed
        ([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]),  # two coincident points
        ([1, 2, 3], [1, 2, 3], [0, 2, 3], [2, 2, 3]),  # point on a segment
        ([0, 0, 0], [1e-12, 0, 0], [0, 0, 0], [0, 1e-12, 0]),  # tiny, touching
    ],
)
def test_coincident_configurations_give_unit_normal(a0, a1, b0, b1):
    out = capsule_distance(a0, a1, 0.05, b0, b1, 0.05)
    assert out.segment_distance == pytest.approx(0.0, abs=1e-15)
    assert np.linalg.norm(out.normal) == pytest.approx(1.0, abs=1e-12)
    d1 = np.subtract(a1, a0)
    if np.linalg.norm(d1) > 1e-6:
        assert abs(np.dot(out.normal, d1)) < 1e-12  # perpendicular to the collinear axis


def test_degenerate_stress_batch():
    """100k pairs whose coordinates come from a small set mixing grid values, tiny and
    denormal-prone magnitudes: exact coincidences, parallels, zero and tiny lengths."""
    values = np.array([0.0, 1.0, -1.0, 0.5, 1e-12, -1e-12, 1e-148, 1e-300, 1e-8, 0.3])
    rng = np.random.default_rng(11)
    a0, a1, b0, b1 = values[rng.integers(0, len(values), (4, 100_000, 3))]
    cap = capsule_distance(a0, a1, 0.0, b0, b1, 0.0)
    for x in (cap.distance, cap.normal, cap.point_a, cap.point_b, cap.s, cap.t):
        assert np.all(np.isfinite(x))
    np.testing.assert_allclose(np.linalg.norm(cap.normal, axis=-1), 1.0, atol=1e-12)
    # our points lie on the segments, so our distance is never below the true one; the float
    # enumeration oracle is an upper bound too (its interior solve fails when nearly parallel)
    assert np.all(cap.distance <= oracle_distance(a0, a1, b0, b1) + 1e-12)
    k = 1500
    exact = np.array([exact_distance(*x) for x in zip(a0[:k], a1[:k], b0[:k], b1[:k])])
    np.testing.assert_allclose(cap.distance[:k], exact, rtol=0, atol=1e-14)


def test_parallel_overlapping_distance_and_valid_points():
    out = segment_closest_points([0, 0, 0], [0, 0, 1], [0.3, 0, 0.4], [0.3, 0, 3])
    assert out.distance == pytest.approx(0.3, abs=1e-15)
    assert np.linalg.norm(out.point_b - out.point_a) == pytest.approx(0.3, abs=1e-15)
    assert 0.4 - 1e-15 <= out.point_a[2] <= 1.0 + 1e-15


@pytest.mark.parametrize("angle", [1e-16, 1e-15, 1e-14, 1e-13, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2])
def test_nearly_parallel_is_accurate(angle):
    """Nearly (anti)parallel, overlapping, touching or 1 nm apart: exact to ~1e-15 m. The cross
    product form of the line solution avoids the cancellation of a e − b²; below the parallel
    threshold (|sin| ≤ 1e-14) the fallback errs by at most length · |sin angle|."""
    n = 60
    rng = np.random.default_rng(int(-np.log10(angle)))
    rot = Rotation.random(n, random_state=2).as_matrix()
    d, u, w = rot[:, :, 2], rot[:, :, 0], rot[:, :, 1]
    a0 = rng.uniform(-0.2, 0.2, (n, 3))
    a1 = a0 + 0.3 * d
    b0 = a0 + rng.uniform(-0.3, 0.3, (n, 1)) * d + rng.choice([0.0, 1e-9, 1e-3], (n, 1)) * w
    b1 = b0 + rng.choice([-0.2, 0.2], (n, 1)) * (np.cos(angle) * d + np.sin(angle) * u)
    got = segment_closest_points(a0, a1, b0, b1).distance
    want = np.array([exact_distance(*x) for x in zip(a0, a1, b0, b1)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)


def test_batched_broadcasting():
    a0 = np.zeros((4, 1, 3))
    a1 = np.array([1.0, 0, 0])
    b0 = np.random.default_rng(0).normal(size=(5, 3))
    out = segment_closest_points(a0, a1, b0, b0 + 1)
    assert out.distance.shape == (4, 5) and out.point_a.shape == (4, 5, 3)
    cap = capsule_distance(a0, a1, np.full((4, 5), 0.1), b0, b0 + 1, 0.0)
    assert cap.distance.shape == (4, 5) and cap.normal.shape == (4, 5, 3)


# --------------------------------------------------------------------------- hypothesis

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
# values from a small grid (exact parallels, collinears, coincidences) or tiny perturbations
degenerate = st.one_of(
    coord,
    st.sampled_from([0.0, 0.5, -0.5, 1.0]),
    st.sampled_from([0.0, 1e-12, -1e-12, 1e-300]),
)
point = st.lists(degenerate, min_size=3, max_size=3).map(np.array)


@settings(max_examples=300, deadline=None)
@given(point, point, point, point, st.floats(0, 0.2), st.floats(0, 0.2))
@example(  # found by hypothesis: the cross product of a tiny and a tinier segment is denormal
    np.zeros(3), np.array([0, 0, 1e-12]), np.array([0, 4.47e-148, 0]), np.zeros(3), 0.0, 0.0
)
def test_never_nan_and_consistent(a0, a1, b0, b1, ra, rb):
    seg = segment_closest_points(a0, a1, b0, b1)
    cap = capsule_distance(a0, a1, ra, b0, b1, rb)
    for x in (seg.distance, seg.s, seg.t, seg.point_a, seg.point_b, cap.normal, cap.point_a):
        assert np.all(np.isfinite(x))
    assert 0 <= seg.s <= 1 and 0 <= seg.t <= 1
    assert np.linalg.norm(cap.normal) == pytest.approx(1.0, abs=1e-12)
    assert seg.distance == pytest.approx(exact_distance(a0, a1, b0, b1), abs=1e-12)
    assert cap.distance == pytest.approx(seg.distance - ra - rb, abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(point, point, point, point)
def test_symmetry(a0, a1, b0, b1):
    ab = segment_closest_points(a0, a1, b0, b1)
    ba = segment_closest_points(b0, b1, a0, a1)
    assert ab.distance == pytest.approx(ba.distance, abs=1e-12)
    rev = segment_closest_points(a1, a0, b1, b0)  # reversing both directions
    assert rev.distance == pytest.approx(ab.distance, abs=1e-12)
    d1, d2 = a1 - a0, b1 - b0
    n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
    if n1 > 1e-2 and n2 > 1e-2 and np.linalg.norm(np.cross(d1, d2)) > 1e-2 * n1 * n2:
        # unique closest points: swapping A and B swaps them
        np.testing.assert_allclose(ba.point_a, ab.point_b, atol=1e-9)
        np.testing.assert_allclose(ba.point_b, ab.point_a, atol=1e-9)
        assert rev.s == pytest.approx(1 - ab.s, abs=1e-9)
        capab = capsule_distance(a0, a1, 0.1, b0, b1, 0.05)
        capba = capsule_distance(b0, b1, 0.05, a0, a1, 0.1)
        if capab.segment_distance > 1e-6:
            np.testing.assert_allclose(capba.normal, -capab.normal, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(point, point, point, point, st.integers(0, 2**32 - 1))
def test_rigid_motion_invariance(a0, a1, b0, b1, seed):
    rng = np.random.default_rng(seed)
    rot = Rotation.random(random_state=seed).as_matrix()
    shift = rng.uniform(-3, 3, 3)
    moved = segment_closest_points(*(rot @ x + shift for x in (a0, a1, b0, b1)))
    base = segment_closest_points(a0, a1, b0, b1)
    assert moved.distance == pytest.approx(base.distance, abs=1e-11)
    # the moved closest points are a closest pair of the original problem, moved
    back_a = rot.T @ (moved.point_a - shift)
    back_b = rot.T @ (moved.point_b - shift)
    assert np.linalg.norm(back_b - back_a) == pytest.approx(base.distance, abs=1e-11)
    assert np.linalg.norm(np.cross(back_a - a0, a1 - a0)) < 1e-10 + 1e-10 * np.linalg.norm(a1 - a0)


@settings(max_examples=200, deadline=None)
@given(point, point, point, point)
def test_distance_below_any_sampled_pair(a0, a1, b0, b1):
    d = segment_closest_points(a0, a1, b0, b1).distance
    u = np.linspace(0, 1, 21)
    pa = a0 + u[:, None] * (a1 - a0)
    pb = b0 + u[:, None] * (b1 - b0)
    sampled = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1)
    assert d <= sampled.min() + 1e-12


# --------------------------------------------------------------------------- CasADi replay


def test_casadi_replay_matches_numpy(pairs):
    ops = CasadiOps()
    a0, a1, b0, b1 = (ca.SX.sym(n, 3) for n in ("a0", "a1", "b0", "b1"))
    s, t = closest_parameters(a0, a1, b0, b1, ops)
    pa, pb = a0 + s * (a1 - a0), b0 + t * (b1 - b0)
    normal, dist = contact_normal(a0, a1, b0, b1, pa, pb, ops)
    fn = ca.Function("seg", [a0, a1, b0, b1], [s, t, dist, normal])
    n = 4000
    sl = slice(0, n)  # every family is represented (family = index mod 10)
    args = [pairs[k][sl].T for k in ("a0", "a1", "b0", "b1")]
    cs, ct, cdist, cnormal = (np.asarray(x) for x in fn.map(n)(*args))
    o = pairs["ours"]
    np.testing.assert_allclose(cs.ravel(), o.s[sl], rtol=0, atol=1e-10)
    np.testing.assert_allclose(ct.ravel(), o.t[sl], rtol=0, atol=1e-10)
    np.testing.assert_allclose(cdist.ravel(), o.segment_distance[sl], rtol=0, atol=1e-10)
    np.testing.assert_allclose(cnormal.T, o.normal[sl], rtol=0, atol=1e-10)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "args,match",
    [
        (([0, 0], [1, 0], [0, 1], [1, 1]), "shape"),
        (([0, 0, np.nan], [1, 0, 0], [0, 1, 0], [1, 1, 0]), "non-finite"),
        (([0, 0, 0], [1, 0, np.inf], [0, 1, 0], [1, 1, 0]), "non-finite"),
        ((np.zeros((2, 3)), np.zeros((3, 3)), [0, 1, 0], [1, 1, 0]), "broadcast"),
        (("abc", [1, 0, 0], [0, 1, 0], [1, 1, 0]), "numeric"),
    ],
)
def test_bad_segment_input(args, match):
    with pytest.raises(InputError, match=match):
        segment_closest_points(*args)
    with pytest.raises(ValueError):
        segment_closest_points(*args)


def test_bad_radius():
    with pytest.raises(InputError, match="rb must be ≥ 0"):
        capsule_distance([0, 0, 0], [1, 0, 0], 0.1, [0, 1, 0], [1, 1, 0], -0.1)
    with pytest.raises(InputError, match="non-finite"):
        capsule_distance([0, 0, 0], [1, 0, 0], np.nan, [0, 1, 0], [1, 1, 0], 0.1)
    with pytest.raises(InputError, match="radii must broadcast"):
        capsule_distance(np.zeros((2, 3)), [1, 0, 0], [0.1, 0.1, 0.1], [0, 1, 0], [1, 1, 0], 0.1)
