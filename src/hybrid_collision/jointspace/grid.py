"""Uniform test grids over a joint-space box: exact collision labels, dS, coverage, components.

Axes: a periodic side has ``n`` nodes lower + i·2π/n (the upper side is the lower one again),
a bounded side ``n`` nodes from lower to upper included. Arrays are in ``indexing="ij"`` order:
value[i0, i1, (i2)] belongs to (axes[0][i0], axes[1][i1], ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.validation import check_memory


@dataclass
class JointSpaceGrid:
    """Grid ``axes`` (k arrays), ``in_collision`` and ``d`` (dS, rad) of shape (n0, n1, (n2))."""

    axes: list[np.ndarray]
    in_collision: np.ndarray
    d: np.ndarray

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes)

    @property
    def q(self) -> np.ndarray:
        """The grid nodes as (G, k), G = prod(shape), in ``ij`` order."""
        return grid_points(self.axes)


def grid_bytes_per_node(k: int) -> int:
    """Estimated peak bytes per node of labelling a k-D grid: its coordinates twice (mesh, stacked),
    the witness, offset and Jacobian of its distance (k floats each), four scalars and its flag."""
    return 8 * (5 * k + 4) + 1


def grid_resolution(resolution, k: int) -> tuple[int, ...]:
    """``resolution`` (an int or one per joint, each ≥ 2) as k ints, refused up front when labelling
    that grid cannot fit in this machine's memory (:func:`grid_bytes_per_node`)."""
    res = (resolution,) * k if np.isscalar(resolution) else tuple(resolution)
    if len(res) != k or any(int(r) != r or r < 2 for r in res):
        raise InputError(f"grid resolution must be an integer ≥ 2 or {k} of them, got {resolution!r}")
    res = tuple(int(r) for r in res)
    nodes = math.prod(res)
    per_node = grid_bytes_per_node(k)
    check_memory(nodes * per_node, f"a {' × '.join(map(str, res))} grid ({nodes:.3g} nodes)",
                 lambda memory: "lower the grid resolution (the config's grid, or `sample --grid`) to at most "
                                f"about {int((memory / per_node) ** (1 / k)):,} per joint here")
    return res


def grid_axes(box: JointBox, resolution) -> list[np.ndarray]:
    """Node coordinates along each side (see module doc)."""
    res = grid_resolution(resolution, box.k)
    axes = []
    for j, n in enumerate(res):
        if box.periodic[j]:
            axes.append(box.lower[j] + np.arange(n) * (box.span[j] / n))
        else:
            axes.append(np.linspace(box.lower[j], box.upper[j], n))
    return axes


def grid_points(axes) -> np.ndarray:
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def boundary_cells(in_collision: np.ndarray, periodic) -> np.ndarray:
    """Cells whose 2^k corner nodes do not all share one label: bool array, one entry per cell
    (indexed by its lowest corner). A periodic side has n cells (wrapping), a bounded one n − 1."""
    c = np.asarray(in_collision, dtype=bool)
    k = c.ndim
    any_c = c.copy()
    all_c = c.copy()
    for axis in range(k):
        shifted_any = np.roll(any_c, -1, axis=axis)
        shifted_all = np.roll(all_c, -1, axis=axis)
        any_c = any_c | shifted_any
        all_c = all_c & shifted_all
    mixed = any_c & ~all_c
    index = tuple(slice(None) if periodic[a] else slice(0, c.shape[a] - 1) for a in range(k))
    return mixed[index]


def cell_centres(axes, periodic, cells: np.ndarray) -> np.ndarray:
    """Centres (C, k) of the selected cells (bool mask from :func:`boundary_cells`)."""
    idx = np.argwhere(cells)
    out = np.empty(idx.shape, dtype=float)
    for a, ax in enumerate(axes):
        step = (ax[1] - ax[0]) if len(ax) > 1 else 0.0
        out[:, a] = ax[idx[:, a]] + 0.5 * step
    return out


def surface_coverage(grid: JointSpaceGrid, surface, box: JointBox, radius: float | None = None) -> float:
    """Fraction of the grid's boundary cells with a surface point within ``radius`` of the cell
    centre (default: one cell diagonal). 1.0 when the grid has no boundary cell."""
    cells = boundary_cells(grid.in_collision, box.periodic)
    if not cells.any():
        return 1.0
    steps = np.array([ax[1] - ax[0] for ax in grid.axes])
    radius = float(np.linalg.norm(steps)) if radius is None else float(radius)
    centres = box.wrap(cell_centres(grid.axes, box.periodic, cells))
    tree = cKDTree(box.tree_coords(np.asarray(surface, dtype=float)), boxsize=box.boxsize)
    dist, _ = tree.query(box.tree_coords(centres), distance_upper_bound=radius)
    return float(np.mean(np.isfinite(dist)))


def connected_components(mask: np.ndarray, periodic) -> tuple[np.ndarray, int]:
    """Face-connected components of a boolean grid, periodic sides wrapping. Labels 1..n
    (0 outside the mask) and n."""
    mask = np.asarray(mask, dtype=bool)
    labels, n = ndimage.label(mask)
    parent = np.arange(n + 1)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for axis in range(mask.ndim):
        if not periodic[axis]:
            continue
        first = np.take(labels, 0, axis=axis).ravel()
        last = np.take(labels, -1, axis=axis).ravel()
        for a, b in zip(first, last):
            if a and b:
                ra, rb = find(a), find(b)
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([find(i) for i in range(n + 1)])
    uniq = np.unique(roots[1:]) if n else np.array([], dtype=int)
    remap = np.zeros(n + 1, dtype=int)
    for new, root in enumerate(uniq, start=1):
        remap[roots == root] = new
    remap[0] = 0
    return remap[labels], int(len(uniq))
