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
2. *densification*, in rounds that at most triple the count: new configurations are drawn
   around surface points found so far (Gaussian, one sample spacing wide; parents picked with
   weight 1 / number of surface points within two spacings, so sparse parts fill in first),
   labelled, and bisected towards the nearest labelled configuration of the other label
   (random points or bracket ends), until ``n_surface`` points exist;
3. fallback when the random set has no short pair (tiny sets): random colliding/free pairs
   (the paper's original scheme).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.signed_distance import make_tree


@dataclass
class SurfaceSample:
    """Surface points (M, k), the colliding (``inside``) and free (``outside``) bracket ends."""

    surface: np.ndarray
    inside: np.ndarray
    outside: np.ndarray
    stages: dict


def bisect(oracle: CollisionOracle, q_in, q_out, tolerance: float) -> SurfaceSample:
    """Bisect every segment [q_in[i] (colliding), q_out[i] (free)] to a bracket ≤ ``tolerance``.

    ``q_in``/``q_out`` (M, k) must be labelled colliding/free by ``oracle`` (not re-checked).
    Vectorised: each step checks the midpoints of all still-long brackets in one batch.
    """
    box: JointBox = oracle.pair.joint_box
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
    steps = 0
    while True:
        active = np.flatnonzero(length * (t_out - t_in) > tolerance)
        if active.size == 0:
            break
        t_mid = 0.5 * (t_in[active] + t_out[active])
        hit = oracle.in_collision(box.wrap(q_in[active] + t_mid[:, None] * delta[active]))
        t_in[active[hit]] = t_mid[hit]
        t_out[active[~hit]] = t_mid[~hit]
        steps += 1
    # Bracket ends are recomputed with the same arithmetic as the checked midpoints.
    inside = np.where((t_in == 0)[:, None], box.wrap(q_in), box.wrap(q_in + t_in[:, None] * delta))
    outside = np.where((t_out == 1)[:, None], box.wrap(q_out), box.wrap(q_in + t_out[:, None] * delta))
    surface = box.wrap(q_in + (0.5 * (t_in + t_out))[:, None] * delta)
    return SurfaceSample(surface=surface, inside=inside, outside=outside, stages={"bisection_steps": steps})


def _tree(box: JointBox, q: np.ndarray) -> cKDTree:
    return make_tree(box, q)


def _clip_to_box(box: JointBox, q: np.ndarray) -> np.ndarray:
    q = box.wrap(q)
    bounded = ~box.periodic
    q[:, bounded] = np.clip(q[:, bounded], box.lower[bounded], box.upper[bounded])
    return q


def sample_surface(
    oracle: CollisionOracle,
    q: np.ndarray,
    in_collision: np.ndarray,
    n_surface: int,
    rng: np.random.Generator,
    tolerance: float = 1e-3,
) -> SurfaceSample:
    """``n_surface`` points of S from labelled random configurations ``q`` (N, k) (module doc)."""
    box: JointBox = oracle.pair.joint_box
    n_surface = int(n_surface)
    if n_surface < 1:
        raise InputError(f"n_surface must be ≥ 1, got {n_surface}")
    coll = np.flatnonzero(in_collision)
    free = np.flatnonzero(~in_collision)
    if coll.size == 0 or free.size == 0:
        which = "never collides" if coll.size == 0 else "is always in collision"
        raise InputError(
            f"pair {oracle.pair.name!r} {which} on {len(q)} random configurations of the box "
            f"{box.describe()['box']}: there is no collision surface to sample; check the bodies, "
            "the joints, the box and q_rest (or sample more configurations)"
        )
    spacing = (box.volume / len(q)) ** (1.0 / box.k)
    stages: dict = {"spacing": spacing}

    # 1. boundary pairs: colliding point → nearest free point, when close.
    workers = oracle.jobs
    dist, nn = _tree(box, q[free]).query(box.tree_coords(q[coll]), workers=workers)
    close = np.flatnonzero(dist <= 2.0 * spacing)
    if close.size > n_surface:
        close = np.sort(rng.choice(close, size=n_surface, replace=False))
    seeds_in, seeds_out = q[coll[close]], q[free[nn[close]]]
    if close.size == 0:  # 3. fallback: random colliding/free pairs
        m = min(n_surface, coll.size)
        pick = np.sort(rng.choice(coll.size, size=m, replace=False))
        seeds_in = q[coll[pick]]
        seeds_out = q[free[rng.integers(0, free.size, size=m)]]
        stages["random_pairs"] = m
    found = bisect(oracle, seeds_in, seeds_out, tolerance)
    stages["boundary_pairs"] = int(close.size)
    surface, inside, outside = [found.surface], [found.inside], [found.outside]
    count = len(found.surface)

    # 2. densification around the points found, towards the nearest opposite label.
    labelled_q = [q, found.inside, found.outside]
    labelled_c = [in_collision, np.ones(count, bool), np.zeros(count, bool)]
    rounds = 0
    while count < n_surface:
        need = min(n_surface - count, 2 * count)
        all_s = np.concatenate(surface)
        # Parents drawn with weights 1 / (surface points nearby): thin parts fill in first.
        crowd = _tree(box, all_s).query_ball_point(
            box.tree_coords(all_s), r=2.0 * spacing, return_length=True, workers=workers
        )
        weight = 1.0 / np.asarray(crowd, dtype=float)
        parents = all_s[rng.choice(len(all_s), size=need, p=weight / weight.sum())]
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
        more = bisect(oracle, q_in, q_out, tolerance)
        surface.append(more.surface)
        inside.append(more.inside)
        outside.append(more.outside)
        labelled_q += [probe, more.inside, more.outside]
        labelled_c += [probe_c, np.ones(need, bool), np.zeros(need, bool)]
        count += need
        rounds += 1
    stages["densify_rounds"] = rounds
    out = SurfaceSample(
        surface=np.concatenate(surface)[:n_surface],
        inside=np.concatenate(inside)[:n_surface],
        outside=np.concatenate(outside)[:n_surface],
        stages=stages,
    )
    return out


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
