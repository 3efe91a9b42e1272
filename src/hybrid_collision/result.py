"""The result of evaluating a collision model at one or many configurations."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class CollisionResult:
    """Distances ``(..., P)`` and Jacobians ``(..., P, n)`` w.r.t. the joint velocities.

    ``units[k]`` is ``"m"`` for a capsule pair and ``"rad"`` for a joint-space pair.
    """

    distances: np.ndarray
    jacobians: np.ndarray
    pair_names: list[str]
    units: list[str]

    def __getitem__(self, pair: str) -> tuple[np.ndarray, np.ndarray]:
        """``(distance, jacobian_row)`` of one pair, by name."""
        try:
            k = self.pair_names.index(pair)
        except ValueError:
            from hybrid_collision.errors import InputError

            raise InputError(f"no pair {pair!r}; pairs are: {', '.join(self.pair_names)}") from None
        return self.distances[..., k], self.jacobians[..., k, :]

    def as_dict(self, jacobians: bool = False) -> dict:
        out = {"pair_names": list(self.pair_names), "units": list(self.units),
               "distances": np.asarray(self.distances).tolist()}
        if jacobians:
            out["jacobians"] = np.asarray(self.jacobians).tolist()
        return out
