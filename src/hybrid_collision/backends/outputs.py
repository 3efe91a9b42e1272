"""Preallocated outputs of a batched evaluation: new arrays, or the caller's ``out=`` checked once."""

from __future__ import annotations

import math

import numpy as np

from hybrid_collision.result import CollisionResult
from hybrid_collision.validation import checked_out


class BatchOutputs:
    """Distances (..., P) and Jacobians (..., P, n) written chunk by chunk (rows ``start:stop`` of
    the flattened batch)."""

    def __init__(self, batch: tuple[int, ...], n_pairs: int, nq: int, jacobians: bool,
                 out: CollisionResult | None = None) -> None:
        self.out = out
        n = math.prod(batch)
        if out is None:
            self.d = np.empty(batch + (n_pairs,))
            self.jac = np.empty(batch + (n_pairs, nq)) if jacobians else None
        else:
            self.d = checked_out(out.distances, batch + (n_pairs,), "out.distances")
            self.jac = checked_out(out.jacobians, batch + (n_pairs, nq), "out.jacobians") if jacobians else None
        self._d = self.d.reshape(n, n_pairs)
        self._jac = None if self.jac is None else self.jac.reshape(n, n_pairs, nq)

    def write(self, start: int, stop: int, d: np.ndarray, jac: np.ndarray | None) -> None:
        self._d[start:stop] = d
        if self._jac is not None:
            self._jac[start:stop] = jac

    def result(self, pair_names: list[str], units: list[str]) -> CollisionResult:
        if self.out is not None:
            return self.out
        return CollisionResult(self.d, self.jac, pair_names, units)
