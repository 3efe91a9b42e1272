"""Sampling the collision surface S = {qR | d(q) = 0} (paper eq. 4) by bisection.

Each colliding configuration is paired with a free one and the segment between them (the
shortest wrapped one on periodic sides) is bisected until the bracket is at most
``tolerance`` radians long (joint-space length). All segments are bisected together: one
bisection step is one batched oracle call. The surface point is the bracket's midpoint; both
bracket ends are kept (``inside`` collides, ``outside`` is free).

Coverage (:func:`sample_surface`):

1. *boundary pairs*: every colliding random configuration whose nearest free random
   configuration lies within ~2 sample spacings is bisected towards it — those pairs sit
   evenly along the whole surface, every component of it;
2. *densification*, in rounds: new configurations are drawn around surface points found so
   far (Gaussian, one sample spacing wide; parents picked with weight 1 / number of surface
   points within two spacings, so sparse parts fill in first), labelled, and bisected towards
   the nearest labelled configuration of the other label — random configurations and earlier
   probes, not bracket ends: those sit on S, and bisecting towards one lands on the old
   surface point again — until ``n_surface`` points exist;
3. fallback when the random set has no short pair (tiny sets): random colliding/free pairs
   (the paper's original scheme).

*Spreading*: a new surface point within ``min_spacing`` of one already kept is dropped, with
its bracket (default :func:`default_min_spacing`); when a round keeps less than
:data:`SPREAD_MIN_KEEP` of its points the spacing halves (down to 0), so the count is always reached.

*Faces of a bounded box* (:func:`sample_faces`): uniform sampling practically never lands in
a collision set that hugs a face of the box (Talos: a sliver ~5 mrad thin at the arm_left_2
limit), yet the faces are part of the range of motion and of every test grid. Configurations
are drawn on each face (and a few within ``tolerance`` inside), labelled, and bisected (a) from
each colliding face point inwards along the face normal to the first free depth (a doubling
walk), (b) within the face between colliding and free face points. Budget
(:func:`face_budget`): :data:`FACE_ROW_SHARE` of the random configurations, at most
:data:`FACE_SURFACE_SHARE` of the surface points; those brackets then seed the densification.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.validation import check_memory
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.signed_distance import make_tree
from hybrid_collision.validation import positive_int

#: Share of the ``n_random`` configurations drawn on the faces of a box with bounded sides.
FACE_ROW_SHARE = 0.05
#: Of those face configurations, the share placed strictly inside, at depth ≤ ``tolerance``.
FACE_NEAR_SHARE = 0.25
#: At most this share of the ``n_surface`` points comes from the face brackets.
FACE_SURFACE_SHARE = 0.1
#: Default ``min_spacing`` of the surface points, in random-sample spacings (never below the tolerance).
MIN_SPACING_FRACTION = 0.1
#: A densification round keeping less than this share of its new points halves ``min_spacing``.
SPREAD_MIN_KEEP = 0.5
#: ``min_spacing`` is at least this many bisection tolerances.
MIN_SPACING_TOLERANCES = 1.0


def sample_bytes_per_configuration(k: int) -> int:
    """Estimated peak bytes per configuration of sampling a k-D dataset: its coordinates (drawn,
    gathered, stored), the witness, offset and Jacobian of its distance (k floats each), five scalars."""
    return 8 * (7 * k + 5)


def check_sample_size(n_random: int, n_surface: int, k: int) -> None:
    """Refuse (:class:`InputError`) up front a dataset of ``n_random`` + ``n_surface`` configurations
    of ``k`` joints that cannot fit in this machine's memory (:func:`sample_bytes_per_configuration`)."""
    per = sample_bytes_per_configuration(k)
    check_memory((n_random + n_surface) * per, f"a dataset of {n_random:,} random + {n_surface:,} surface points",
                 lambda memory: "lower n_random and n_surface (the config's, or `sample --random`/`--surface`) "
                                f"to at most about {memory // per:,} together here")


@dataclass
class SurfaceSample:
    """Surface points (M, k), the colliding (``inside``) and free (``outside``) bracket ends."""

    surface: np.ndarray
    inside: np.ndarray
    outside: np.ndarray
    stages: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.surface.shape[0])

    def take(self, index) -> "SurfaceSample":
        """The brackets at ``index`` (stages kept)."""
        return SurfaceSample(self.surface[index], self.inside[index], self.outside[index], dict(self.stages))

    @classmethod
    def concatenate(cls, parts, stages: dict | None = None) -> "SurfaceSample":
        parts = list(parts)
        return cls(
            surface=np.concatenate([p.surface for p in parts]),
            inside=np.concatenate([p.inside for p in parts]),
            outside=np.concatenate([p.outside for p in parts]),
            stages=dict(stages or {}),
        )

    @classmethod
    def empty(cls, k: int) -> "SurfaceSample":
        z = np.zeros((0, k))
        return cls(z, z.copy(), z.copy(), {})


@dataclass(frozen=True)
class Brackets:
    """Bisected segments: ``inside`` (colliding ends), ``outside`` (free ends), ``surface`` (their
    midpoints), all wrapped into the box; ``steps`` rounds and ``checks`` collision checks spent."""

    inside: np.ndarray
    outside: np.ndarray
    surface: np.ndarray
    steps: int
    checks: int


def bisect_segments(in_collision, box: JointBox, q_in, q_out, tolerance: float) -> Brackets:
    """Bisect every segment [q_in[i] (colliding), q_out[i] (free)] — the shortest way on periodic
    sides — to a bracket ≤ ``tolerance``. ``in_collision``: (M, k) → (M,) bool, called once per
    round on the midpoints of all still-long brackets. The ends are not re-checked."""
    if not tolerance > 0:
        raise InputError(f"tolerance must be > 0 rad, got {tolerance!r}")
    q_in = np.asarray(q_in, dtype=float).reshape(-1, box.k)
    q_out = np.asarray(q_out, dtype=float).reshape(-1, box.k)
    if q_in.shape != q_out.shape:
        raise InputError(f"q_in {q_in.shape} and q_out {q_out.shape} must have the same shape")
    delta = box.difference(q_out, q_in)
    length = np.linalg.norm(delta, axis=1)
    t_in = np.zeros(len(q_in))
    t_out = np.ones(len(q_in))
    steps = checks = 0
    while True:
        active = np.flatnonzero(length * (t_out - t_in) > tolerance)
        if active.size == 0:
            break
        t_mid = 0.5 * (t_in[active] + t_out[active])
        hit = np.asarray(in_collision(box.wrap(q_in[active] + t_mid[:, None] * delta[active])), dtype=bool)
        t_in[active[hit]] = t_mid[hit]
        t_out[active[~hit]] = t_mid[~hit]
        steps += 1
        checks += active.size
    # Bracket ends are recomputed with the same arithmetic as the checked midpoints.
    inside = np.where((t_in == 0)[:, None], box.wrap(q_in), box.wrap(q_in + t_in[:, None] * delta))
    outside = np.where((t_out == 1)[:, None], box.wrap(q_out), box.wrap(q_in + t_out[:, None] * delta))
    surface = box.wrap(q_in + (0.5 * (t_in + t_out))[:, None] * delta)
    return Brackets(inside=inside, outside=outside, surface=surface, steps=steps, checks=checks)


def bisect(oracle: CollisionOracle, q_in, q_out, tolerance: float) -> SurfaceSample:
    """Bisect every segment [q_in[i] (colliding), q_out[i] (free)] to a bracket ≤ ``tolerance``
    (:func:`bisect_segments` with the oracle's exact check, in its pair's box).

    ``q_in``/``q_out`` (M, k) must be labelled colliding/free by ``oracle`` (not re-checked).
    """
    found = bisect_segments(oracle.in_collision, oracle.pair.joint_box, q_in, q_out, tolerance)
    return SurfaceSample(surface=found.surface, inside=found.inside, outside=found.outside,
                         stages={"bisection_steps": found.steps})


def _tree(box: JointBox, q: np.ndarray) -> cKDTree:
    return make_tree(box, q)


def _clip_to_box(box: JointBox, q: np.ndarray) -> np.ndarray:
    q = box.wrap(q)
    bounded = ~box.periodic
    q[:, bounded] = np.clip(q[:, bounded], box.lower[bounded], box.upper[bounded])
    return q


def spread_mask(box: JointBox, kept: np.ndarray, candidates: np.ndarray, min_spacing: float, workers: int = 1) -> np.ndarray:
    """(M,) bool: the candidates kept when each must lie ≥ ``min_spacing`` from every point of
    ``kept`` and from every earlier kept candidate (greedy, in order: deterministic)."""
    m = len(candidates)
    if m == 0 or not min_spacing > 0:
        return np.ones(m, dtype=bool)
    keep = np.ones(m, dtype=bool)
    if len(kept):
        dist, _ = _tree(box, kept).query(box.tree_coords(candidates), distance_upper_bound=min_spacing, workers=workers)
        keep &= ~(dist < min_spacing)
    idx = np.flatnonzero(keep)
    if idx.size > 1:
        pairs = _tree(box, candidates[idx]).query_pairs(min_spacing, output_type="ndarray")
        if len(pairs):
            pairs = np.sort(pairs, axis=1)
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
            alive = np.ones(idx.size, dtype=bool)
            starts = np.searchsorted(pairs[:, 0], np.arange(idx.size + 1))
            for i in range(idx.size):
                if alive[i] and starts[i] < starts[i + 1]:
                    alive[pairs[starts[i] : starts[i + 1], 1]] = False
            keep[idx[~alive]] = False
    return keep


def default_min_spacing(box: JointBox, n_random: int, tolerance: float) -> float:
    """:data:`MIN_SPACING_FRACTION` random-sample spacings, at least ``tolerance``."""
    spacing = (box.volume / max(int(n_random), 1)) ** (1.0 / box.k)
    return max(MIN_SPACING_FRACTION * spacing, MIN_SPACING_TOLERANCES * tolerance)


def sample_surface(
    oracle: CollisionOracle,
    q: np.ndarray,
    in_collision: np.ndarray,
    n_surface: int,
    rng: np.random.Generator,
    tolerance: float = 1e-3,
    *,
    seeds: SurfaceSample | None = None,
    spacing: float | None = None,
    min_spacing: float | None = None,
) -> SurfaceSample:
    """``n_surface`` points of S from labelled configurations ``q`` (N, k) (module doc).

    seeds: brackets found before (e.g. :func:`sample_faces`); they come first in the result,
        count towards ``n_surface`` and are densified like the others.
    spacing: the random-sample spacing (default (volume / N)^(1/k)).
    min_spacing: least distance between two surface points (rad; 0 = no spreading), default
        :func:`default_min_spacing`.
    """
    box: JointBox = oracle.pair.joint_box
    n_surface = positive_int(n_surface, "n_surface")
    coll = np.flatnonzero(in_collision)
    free = np.flatnonzero(~in_collision)
    if coll.size == 0 or free.size == 0:
        which = "never collides" if coll.size == 0 else "is always in collision"
        raise InputError(
            f"pair {oracle.pair.name!r} {which} on {len(q)} random configurations of the box "
            f"{box.describe()['box']}: there is no collision surface to sample; check the bodies, "
            "the joints, the box and q_rest (or sample more configurations)"
        )
    if spacing is None:
        spacing = (box.volume / len(q)) ** (1.0 / box.k)
    spacing = float(spacing)
    r_min = float(default_min_spacing(box, round(box.volume / spacing**box.k), tolerance) if min_spacing is None else min_spacing)
    stages: dict = {"spacing": spacing, "min_spacing": r_min}
    seeds = SurfaceSample.empty(box.k) if seeds is None else seeds.take(slice(0, n_surface))
    parts = [seeds]
    count = len(seeds)
    workers = oracle.jobs
    calls_before = oracle.calls

    def keep(found: SurfaceSample, limit: int) -> SurfaceSample:
        """Spread ``found`` against the points kept so far; at most ``limit`` of them."""
        kept = np.concatenate([p.surface for p in parts])
        mask = spread_mask(box, kept, found.surface, r_min, workers)
        return found.take(np.flatnonzero(mask)[:limit])

    # 1. boundary pairs: colliding point → nearest free point, when close.
    if count < n_surface:
        dist, nn = _tree(box, q[free]).query(box.tree_coords(q[coll]), workers=workers)
        close = np.flatnonzero(dist <= 2.0 * spacing)
        if close.size > n_surface - count:
            close = np.sort(rng.choice(close, size=n_surface - count, replace=False))
        seeds_in, seeds_out = q[coll[close]], q[free[nn[close]]]
        if close.size == 0 and count == 0:  # 3. fallback: random colliding/free pairs
            m = min(n_surface, coll.size)
            pick = np.sort(rng.choice(coll.size, size=m, replace=False))
            seeds_in = q[coll[pick]]
            seeds_out = q[free[rng.integers(0, free.size, size=m)]]
            stages["random_pairs"] = m
        stages["boundary_pairs"] = int(close.size)
        if len(seeds_in):
            found = keep(bisect(oracle, seeds_in, seeds_out, tolerance), n_surface - count)
            parts.append(found)
            count += len(found)
            stages["boundary_kept"] = len(found)

    # 2. densification around the points found, towards the nearest opposite label.
    labelled_q = [q]
    labelled_c = [in_collision]
    rounds, rate, relaxed = 0, 1.0, 0
    while count < n_surface:
        need = min(n_surface - count, 2 * count)
        n_probe = min(int(math.ceil(need / max(rate, SPREAD_MIN_KEEP))), 4 * count)
        all_s = np.concatenate([p.surface for p in parts])
        # Parents drawn with weights 1 / (surface points nearby): thin parts fill in first.
        crowd = _tree(box, all_s).query_ball_point(
            box.tree_coords(all_s), r=2.0 * spacing, return_length=True, workers=workers
        )
        weight = 1.0 / np.asarray(crowd, dtype=float)
        parents = all_s[rng.choice(len(all_s), size=n_probe, p=weight / weight.sum())]
        probe = _clip_to_box(box, parents + rng.normal(scale=spacing, size=parents.shape))
        probe_c = oracle.in_collision(probe)
        lq = np.concatenate(labelled_q)
        lc = np.concatenate(labelled_c)
        q_in = np.empty_like(probe)
        q_out = np.empty_like(probe)
        for want_coll in (True, False):
            rows = np.flatnonzero(probe_c != want_coll)  # probes needing a partner of label want_coll
            if rows.size == 0:
                continue
            pool = lq[lc == want_coll]
            _, j = _tree(box, pool).query(box.tree_coords(probe[rows]), workers=workers)
            if want_coll:
                q_in[rows], q_out[rows] = pool[j], probe[rows]
            else:
                q_in[rows], q_out[rows] = probe[rows], pool[j]
        found = bisect(oracle, q_in, q_out, tolerance)
        kept = keep(found, need)
        rate = len(kept) / max(len(found), 1)
        if rate < SPREAD_MIN_KEEP and r_min > 0:  # the surface is full at this spacing: halve it
            r_min = 0.0 if r_min <= tolerance / 8 else 0.5 * r_min
            relaxed += 1
            if len(kept) == 0:
                kept = found.take(np.flatnonzero(spread_mask(box, all_s, found.surface, r_min, workers))[:need])
        parts.append(kept)
        labelled_q.append(probe)
        labelled_c.append(probe_c)
        count += len(kept)
        rounds += 1
    stages["densify_rounds"] = rounds
    stages["spacing_relaxed"] = relaxed
    stages["final_min_spacing"] = r_min
    stages["surface_oracle_calls"] = int(oracle.calls - calls_before)
    out = SurfaceSample.concatenate(parts, stages)
    return out.take(slice(0, n_surface))


# ---------------------------------------------------------------------------- faces
@dataclass
class FaceSample:
    """Configurations drawn on the faces of the box (``q`` (F, k), ``in_collision`` (F,)) and
    the brackets bisected from them (``found``); ``stages``: counts per kind."""

    q: np.ndarray
    in_collision: np.ndarray
    found: SurfaceSample
    stages: dict = field(default_factory=dict)


def face_budget(box: JointBox, n_random: int, n_surface: int) -> tuple[int, int]:
    """(face configurations, most face surface points) of a dataset: :data:`FACE_ROW_SHARE` of
    ``n_random`` and :data:`FACE_SURFACE_SHARE` of ``n_surface``; (0, 0) when every side is periodic."""
    if box.periodic.all():
        return 0, 0
    return int(round(FACE_ROW_SHARE * n_random)), int(round(FACE_SURFACE_SHARE * n_surface))


def _walk(oracle: CollisionOracle, q0: np.ndarray, direction: np.ndarray,
          tolerance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From colliding points ``q0`` (n, k), step along unit ``direction`` (n, k) at depths
    3·tol, 6·tol, 12·tol, … (until the box ends) to the first free point. Returns (rows that
    found one, their last colliding point, their first free point). (Not 2^i·tol: bisecting
    those lands exactly on ``tol``, which rounding can push over.)"""
    box: JointBox = oracle.pair.joint_box
    n = len(q0)
    with np.errstate(divide="ignore"):
        reach = np.where(np.abs(direction) > 0, box.span / np.abs(direction), np.inf)
    reach[:, box.periodic] = np.inf
    length = np.minimum(reach.min(axis=1), float(np.linalg.norm(box.span)))
    depth_in, depth_out = np.zeros(n), np.zeros(n)
    found = np.zeros(n, dtype=bool)
    depth = np.full(n, 3.0 * tolerance)
    active = np.arange(n)

    def at(rows, d):
        return _clip_to_box(box, q0[rows] + d[:, None] * direction[rows])

    while active.size:
        d = np.minimum(depth[active], length[active])
        hit = oracle.in_collision(at(active, d))
        found[active[~hit]] = True
        depth_out[active[~hit]] = d[~hit]
        depth_in[active[hit]] = d[hit]
        active = active[hit & (d < length[active])]
        depth[active] *= 2.0
    rows = np.flatnonzero(found)
    q_in = np.where((depth_in[rows] == 0)[:, None], q0[rows], at(rows, depth_in[rows]))
    return rows, q_in, at(rows, depth_out[rows])


def box_faces(box: JointBox) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Every face of the box's bounded sides, of every codimension: (joints held, sides
    (0 = lower, 1 = upper)) — the 2b facets, then the edges, …, the corners."""
    bounded = [int(j) for j in np.flatnonzero(~box.periodic)]
    out = []
    for c in range(1, len(bounded) + 1):
        for joints in itertools.combinations(bounded, c):
            for sides in itertools.product((0, 1), repeat=c):
                out.append((joints, sides))
    return out


def _face_rows(box: JointBox, faces, n_rows: int) -> np.ndarray:
    """Configurations per face: 1 per corner (all k sides held), the rest shared by the
    codimensions c = 1, 2, … in proportions 1, 1/2, 1/4, … and evenly within one."""
    codim = np.array([len(j) for j, _ in faces])
    corner = codim == box.k
    per = np.zeros(len(faces), dtype=int)
    per[corner] = 1 if n_rows >= corner.sum() else 0
    left = n_rows - int(per.sum())
    levels = sorted(set(codim[~corner].tolist()))
    if not levels or left <= 0:
        return per
    w = np.array([0.5 ** (c - 1) for c in levels])
    share = np.floor(left * w / w.sum()).astype(int)
    share[0] += left - share.sum()
    for c, m in zip(levels, share):
        idx = np.flatnonzero(codim == c)
        per[idx] = m // idx.size
        per[idx[: m % idx.size]] += 1
    return per


def sample_faces(
    oracle: CollisionOracle,
    n_rows: int,
    n_surface: int,
    rng: np.random.Generator,
    tolerance: float = 1e-3,
    near_share: float = FACE_NEAR_SHARE,
) -> FaceSample:
    """Face configurations and surface brackets of every bounded side (module doc).

    ``n_rows`` configurations spread over the faces of every codimension (:func:`box_faces`,
    :func:`_face_rows`: facets, then edges, … one per corner); other coordinates uniform. Of a
    facet's configurations, ``near_share`` lie at a uniform depth in (0, ``tolerance``] inside.
    Brackets (at most ``n_surface``, half of each kind when both have enough): (a) from every
    colliding face point inwards along each held joint's normal (and the diagonal between them)
    to the first free depth, (b) within each face, colliding ↔ nearest free and free ↔ nearest
    colliding face point.
    """
    box: JointBox = oracle.pair.joint_box
    k = box.k
    n_rows, n_surface = int(n_rows), int(n_surface)
    faces = box_faces(box)
    if not faces or n_rows < 1:
        return FaceSample(np.zeros((0, k)), np.zeros(0, dtype=bool), SurfaceSample.empty(k), {"face_rows": 0})
    per_face = _face_rows(box, faces, n_rows)
    q_parts, face_id, on_face = [], [], []
    for f, ((joints, sides), m) in enumerate(zip(faces, per_face)):
        q = box.uniform(m, rng)
        n_near = int(round(near_share * m)) if len(joints) == 1 else 0
        depth = np.zeros(m)
        depth[m - n_near :] = tolerance * (1.0 - rng.random(n_near))  # (0, tol]
        for j, side in zip(joints, sides):
            q[:, j] = box.lower[j] + depth if side == 0 else box.upper[j] - depth
        q_parts.append(q)
        face_id.append(np.full(m, f))
        on_face.append(depth == 0)
    q_face = np.concatenate(q_parts)
    face_id = np.concatenate(face_id)
    on_face = np.concatenate(on_face)
    c_face = oracle.in_collision(q_face)

    # (b) within each face: colliding ↔ nearest free, free ↔ nearest colliding (on-face points).
    in_pairs = []
    for f in range(len(faces)):
        rows = np.flatnonzero((face_id == f) & on_face)
        cr, fr = rows[c_face[rows]], rows[~c_face[rows]]
        if cr.size == 0 or fr.size == 0:
            continue
        _, j_free = _tree(box, q_face[fr]).query(box.tree_coords(q_face[cr]))
        _, j_coll = _tree(box, q_face[cr]).query(box.tree_coords(q_face[fr]))
        pairs = np.concatenate([np.stack([cr, fr[j_free]], 1), np.stack([cr[j_coll], fr], 1)])
        in_pairs.append(np.unique(pairs, axis=0))
    in_pairs = np.concatenate(in_pairs) if in_pairs else np.zeros((0, 2), dtype=int)
    # (a) inwards from every colliding on-face point: along each held joint, and the diagonal.
    walk_q, walk_u = [], []
    for f, (joints, sides) in enumerate(faces):
        rows = np.flatnonzero((face_id == f) & on_face & c_face)
        if rows.size == 0:
            continue
        inward = np.zeros((len(joints), k))
        for i, (j, side) in enumerate(zip(joints, sides)):
            inward[i, j] = 1.0 if side == 0 else -1.0
        dirs = list(inward) + ([inward.sum(0) / math.sqrt(len(joints))] if len(joints) > 1 else [])
        for u in dirs:
            walk_q.append(q_face[rows])
            walk_u.append(np.broadcast_to(u, (rows.size, k)))
    walk_q = np.concatenate(walk_q) if walk_q else np.zeros((0, k))
    walk_u = np.concatenate(walk_u) if walk_u else np.zeros((0, k))
    # the budget: half each kind, what one kind leaves unused to the other
    n_a = min(len(walk_q), n_surface - min(len(in_pairs), n_surface // 2))
    n_b = min(len(in_pairs), n_surface - n_a)
    if n_a < len(walk_q):
        pick = np.sort(rng.choice(len(walk_q), size=n_a, replace=False))
        walk_q, walk_u = walk_q[pick], walk_u[pick]
    if n_b < len(in_pairs):
        in_pairs = in_pairs[np.sort(rng.choice(len(in_pairs), size=n_b, replace=False))]
    rows_a, a_in, a_out = _walk(oracle, walk_q, walk_u, tolerance)
    q_in = np.concatenate([a_in, q_face[in_pairs[:, 0]]])
    q_out = np.concatenate([a_out, q_face[in_pairs[:, 1]]])
    found = bisect(oracle, q_in, q_out, tolerance) if len(q_in) else SurfaceSample.empty(k)
    stages = {
        "face_rows": int(len(q_face)),
        "face_rows_colliding": int(c_face.sum()),
        "face_walk_brackets": int(rows_a.size),
        "face_in_face_brackets": int(len(in_pairs)),
    }
    found.stages = dict(stages)
    return FaceSample(q=q_face, in_collision=c_face, found=found, stages=stages)


def surface_components(surface, box: JointBox, radius: float) -> tuple[np.ndarray, int]:
    """Connected components of the surface points linked within ``radius`` (periodic images
    included): labels (M,) and their number."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    surface = np.asarray(surface, dtype=float)
    pairs = _tree(box, surface).query_pairs(radius, output_type="ndarray")
    m = len(surface)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m)) if len(pairs) else coo_matrix((m, m))
    n, labels = connected_components(graph, directed=False)
    return labels, int(n)


def bisection_steps(length: float, tolerance: float) -> int:
    """Steps to shrink a segment of ``length`` to ``tolerance``: ceil(log2(length / tolerance))."""
    return max(0, math.ceil(math.log2(length / tolerance)))
