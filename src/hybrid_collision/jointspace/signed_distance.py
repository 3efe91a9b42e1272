"""Signed joint-space distance to the sampled collision surface S (paper eq. 5–7).

dS(qR) = s_coll(qR) · min_{qS ∈ S} ‖qR − qS‖, s_coll = −1 in collision, +1 free (eq. 6);
witness qw = argmin (eq. 7's qw), gradient JS = ∂dS/∂qR = (qR − qw) / dS (eq. 7), with qw
taken at its periodic image nearest to qR. Periodic sides are searched over every image
(diagonals included) through a toroidal ``scipy.spatial.cKDTree``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.validation import as_finite_array


def make_tree(box: JointBox, points: np.ndarray) -> cKDTree:
    """KD-tree of ``points`` in ``box``: toroidal on periodic sides (every image searched).

    Large, unbalanced leaves: queries far from a surface sheet run faster than with the defaults.
    """
    return cKDTree(box.tree_coords(points), boxsize=box.boxsize, leafsize=64, balanced_tree=False)


@dataclass
class SignedDistance:
    """Result of :meth:`SurfaceDistance.signed`: ``d`` (N,), ``witness`` (N, k) inside the box,
    ``jacobian`` (N, k) = ∂dS/∂qR, ``index`` (N,) of the witness in the surface array."""

    d: np.ndarray
    witness: np.ndarray
    jacobian: np.ndarray
    index: np.ndarray


class SurfaceDistance:
    """Nearest-surface-point queries over a sampled surface (M, k) in a :class:`JointBox`.

    ``normals`` (M, k), optional: unit normals pointing to free space, used as the gradient
    for a query that lies exactly on a surface point (where eq. 7 is 0/0).
    """

    def __init__(self, surface, box: JointBox, normals=None, workers: int = 1):
        surface = as_finite_array(surface, "surface", box.k).reshape(-1, box.k)
        if surface.shape[0] == 0:
            raise InputError("surface has no points; sample the collision surface first")
        self.box = box
        self.surface = box.wrap(surface)
        self.normals = None if normals is None else as_finite_array(normals, "normals", box.k).reshape(-1, box.k)
        if self.normals is not None and self.normals.shape != self.surface.shape:
            raise InputError(f"normals must have the shape of surface {self.surface.shape}, got {self.normals.shape}")
        self.workers = int(workers)
        self.tree = make_tree(box, self.surface)

    def nearest(self, qr, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Distances (N, k) and indices (N, k) of the ``k`` nearest surface points (all images)."""
        qr = as_finite_array(qr, "qR", self.box.k).reshape(-1, self.box.k)
        dist, idx = self.tree.query(self.box.tree_coords(qr), k=k, workers=self.workers)
        return np.asarray(dist).reshape(qr.shape[0], k), np.asarray(idx).reshape(qr.shape[0], k)

    def query(self, qr) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Unsigned distance (N,), witness (N, k) in the box, qR − witness image (N, k), index (N,)."""
        qr = as_finite_array(qr, "qR", self.box.k).reshape(-1, self.box.k)
        _, idx = self.nearest(qr)
        idx = idx[:, 0]
        witness = self.surface[idx]
        diff = self.box.difference(qr, witness)
        return np.linalg.norm(diff, axis=1), witness, diff, idx

    def signed(self, qr, in_collision) -> SignedDistance:
        """dS (eq. 6), witness, JS (eq. 7) for configurations whose collision flag is known."""
        qr = as_finite_array(qr, "qR", self.box.k).reshape(-1, self.box.k)
        flags = np.asarray(in_collision)
        if flags.shape != (qr.shape[0],) or flags.dtype != bool:
            raise InputError(f"in_collision must be a bool array of shape ({qr.shape[0]},), got {flags.dtype} {flags.shape}")
        dist, witness, diff, idx = self.query(qr)
        sign = np.where(flags, -1.0, 1.0)
        d = sign * dist
        jac = np.zeros_like(diff)
        pos = dist > 0
        jac[pos] = diff[pos] / d[pos, None]
        if (~pos).any() and self.normals is not None:
            jac[~pos] = self.normals[idx[~pos]]
        return SignedDistance(d=d, witness=witness, jacobian=jac, index=idx)


def local_pca(surface: np.ndarray, box: JointBox, neighbours: int, tol=None) -> tuple[np.ndarray, np.ndarray]:
    """Local PCA of a sampled surface (M, k): for each sample, its ``neighbours`` nearest samples
    (itself included; periodic images too) → (the direction of least spread (M, k), sign
    arbitrary; the eigenvalues (M, k), ascending). With ``tol`` (the bisection tolerance, scalar or
    per sample), neighbours closer than 3 × ``tol`` are left out — near-duplicates only carry
    bisection noise and would turn the direction at random — unless fewer than k + 1 would remain."""
    m, k = surface.shape
    nb = min(m, int(neighbours))
    dist, idx = make_tree(box, surface).query(box.tree_coords(surface), k=nb)
    dist, idx = np.asarray(dist).reshape(m, nb), np.asarray(idx).reshape(m, nb)
    rel = box.difference(surface[idx], surface[:, None, :])  # (M, nb, k), minimal images around each sample
    if tol is None:
        rel -= rel.mean(axis=1, keepdims=True)
    else:
        tol = np.broadcast_to(np.asarray(tol, dtype=np.float64), (m,))
        w = (dist >= 3.0 * tol[:, None]).astype(np.float64)
        w[:, 0] = 1.0  # the sample itself
        w[w.sum(axis=1) < k + 1] = 1.0
        mean = np.einsum("mn,mni->mi", w, rel) / w.sum(axis=1, keepdims=True)
        rel = (rel - mean[:, None, :]) * np.sqrt(w)[:, :, None]
    vals, vecs = np.linalg.eigh(np.einsum("mni,mnj->mij", rel, rel))
    return vecs[:, :, 0], vals


def surface_normals(surface, box: JointBox, inside, outside, neighbours: int = 8) -> np.ndarray:
    """Unit normals (M, k) of the sampled surface, pointing from collision to free space.

    Local PCA: the direction of least spread of the ``neighbours`` nearest surface points
    (periodic images included), oriented along (outside − inside) of the point's bisection
    bracket. Where the neighbourhood is degenerate the bracket direction is used; in one joint
    (k = 1) the surface is a set of points and the bracket direction (±1) is the normal.
    """
    surface = box.wrap(surface)
    m, k = surface.shape
    along = box.difference(outside, inside)
    along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-300)
    if m <= k or k == 1:
        return along
    normal, vals = local_pca(surface, box, neighbours)
    degenerate = vals[:, 1] <= 1e-12 * np.maximum(vals[:, -1], 1e-300)
    normal[degenerate] = along[degenerate]
    flip = np.einsum("mi,mi->m", normal, along) < 0
    normal[flip] *= -1.0
    return normal
