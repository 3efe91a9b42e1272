"""The sampling box of a joint subspace: bounds, periodic sides, wrapping, shortest differences."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class JointBox:
    """Axis-aligned box in qR: ``lower``/``upper`` (k,), ``periodic`` (k,) bool.

    A periodic side spans exactly 2π and its coordinate wraps into [lower, lower + 2π);
    a bounded side does not wrap.
    """

    lower: np.ndarray
    upper: np.ndarray
    periodic: np.ndarray

    @property
    def k(self) -> int:
        return int(self.lower.shape[0])

    @property
    def span(self) -> np.ndarray:
        return self.upper - self.lower

    @property
    def volume(self) -> float:
        return float(np.prod(self.span))

    def wrap(self, q) -> np.ndarray:
        """Periodic coordinates wrapped into [low, low + 2π); bounded ones unchanged (copy)."""
        out = np.array(q, dtype=float, copy=True)
        p = self.periodic
        if p.any():
            x = out[..., p]
            lo, hi = self.lower[p], self.upper[p]
            w = lo + np.mod(x - lo, TWO_PI)
            w = np.where(w >= hi, lo, w)  # rounding can land exactly on the excluded upper side
            # values already in [low, high) are kept bit for bit (wrapping is idempotent)
            out[..., p] = np.where((x >= lo) & (x < hi), x, w)
        return out

    def difference(self, qa, qb) -> np.ndarray:
        """qa − qb with periodic coordinates along the shortest way, in [−π, π)."""
        diff = np.asarray(qa, dtype=float) - np.asarray(qb, dtype=float)
        p = self.periodic
        if p.any():
            diff[..., p] = np.mod(diff[..., p] + math.pi, TWO_PI) - math.pi
        return diff

    def uniform(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` configurations uniform in the box."""
        return self.wrap(self.lower + rng.random((int(n), self.k)) * self.span)

    # KD-tree coordinates: shifted to start at 0; periodic sides get a toroidal box of 2π.
    def tree_coords(self, q) -> np.ndarray:
        x = self.wrap(q) - self.lower
        p = self.periodic
        x[..., p] = np.minimum(x[..., p], np.nextafter(TWO_PI, 0.0))
        return x

    @property
    def boxsize(self) -> np.ndarray | None:
        """``scipy.spatial.cKDTree`` boxsize: 2π on periodic sides, 0 (no wrap) elsewhere."""
        if not self.periodic.any():
            return None
        return np.where(self.periodic, TWO_PI, 0.0)

    def images(self) -> np.ndarray:
        """(3^p, k) shifts of the periodic images (diagonals included; zero shift first)."""
        p = np.flatnonzero(self.periodic)
        shifts = [np.zeros(self.k)]
        if p.size == 0:
            return np.array(shifts)
        grids = np.stack(np.meshgrid(*([[-1.0, 0.0, 1.0]] * len(p)), indexing="ij"), -1).reshape(-1, len(p))
        for g in grids:
            if np.any(g != 0):
                s = np.zeros(self.k)
                s[p] = g * TWO_PI
                shifts.append(s)
        return np.array(shifts)

    def describe(self) -> dict:
        return {
            "box": np.stack([self.lower, self.upper], 1).tolist(),
            "periodic": [bool(v) for v in self.periodic],
        }

    @classmethod
    def from_description(cls, box, periodic) -> "JointBox":
        box = np.asarray(box, dtype=float)
        return cls(lower=box[:, 0].copy(), upper=box[:, 1].copy(), periodic=np.asarray(periodic, dtype=bool))
