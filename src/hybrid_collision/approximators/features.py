"""Input map of the joint-space approximators (paper §III-C-3).

A periodic joint (its box spans one full turn, 2π) enters as ``[cos q, sin q]`` — the paper's
``x = [cos qR, sin qR]``; a bounded joint enters scaled to ``[-1, 1]`` over its box. The feature
vector is ``[cos q_p..., sin q_p..., scaled q_b...]`` (periodic dimensions first, in their order,
then the bounded ones), so a 2-D all-periodic input has width 4 and a 3-D one width 6, as in the
paper's ``[4, 8, 1]`` and ``[6, 18, 1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi
import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import bool_list

#: Tolerance on "the box of a periodic dimension spans exactly 2π".
PERIOD_TOL = 1e-9


def default_box(n_dims: int) -> np.ndarray:
    """``[-π, π]`` in every dimension, shape (n_dims, 2)."""
    return np.tile([-math.pi, math.pi], (n_dims, 1)).astype(np.float64)


def check_box_periodic(periodic, box, n_dims: int | None = None) -> tuple[tuple[bool, ...], np.ndarray]:
    """Validate ``periodic`` (k bools, default all True) and ``box`` (k × [low, high], default [-π, π]).

    Either may be ``None`` if the other (or ``n_dims``) fixes the dimension.
    """
    if box is not None:
        try:
            box_arr = np.array(box, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"box must be a (k, 2) array of [low, high] per joint, got {box!r}") from None
        if box_arr.ndim != 2 or box_arr.shape[1] != 2:
            raise InputError(f"box must have shape (k, 2) ([low, high] per joint), got {box_arr.shape}")
        if not np.all(np.isfinite(box_arr)) or not np.all(box_arr[:, 0] < box_arr[:, 1]):
            raise InputError(f"box must be finite with low < high in every row, got {box_arr.tolist()}")
        k = box_arr.shape[0]
    else:
        box_arr = None
        k = None
    if periodic is not None:
        per = bool_list(periodic, "periodic")
        if k is not None and len(per) != k:
            raise InputError(f"periodic has {len(per)} entries but box has {k} rows; give one per joint")
        k = len(per)
    else:
        per = None
    if k is None:
        k = n_dims
    if k is None:
        raise InputError("give periodic or box (or fit data) to fix the number of joints")
    if n_dims is not None and k != n_dims:
        raise InputError(f"the approximator is set up for {k} joints but the data has {n_dims} columns")
    if k < 1:
        raise InputError("an approximator needs at least one input joint")
    if per is None:
        per = (True,) * k
    if box_arr is None:
        box_arr = default_box(k)
    widths = box_arr[:, 1] - box_arr[:, 0]
    for j, p in enumerate(per):
        if p and abs(widths[j] - 2.0 * math.pi) > PERIOD_TOL:
            raise InputError(
                f"joint {j} is marked periodic but its box {box_arr[j].tolist()} does not span 2π; "
                "mark it bounded (periodic=False) or give a box of width 2π"
            )
    return per, box_arr


@dataclass(frozen=True)
class FeatureMap:
    """``q (..., k)`` ↦ ``x (..., m)``: cos/sin of the periodic joints, scaled bounded joints."""

    periodic: tuple[bool, ...]
    box: np.ndarray  # (k, 2)

    @property
    def n_dims(self) -> int:
        return len(self.periodic)

    @property
    def periodic_idx(self) -> np.ndarray:
        return np.flatnonzero(np.array(self.periodic, dtype=bool))

    @property
    def bounded_idx(self) -> np.ndarray:
        return np.flatnonzero(~np.array(self.periodic, dtype=bool))

    @property
    def n_features(self) -> int:
        return 2 * len(self.periodic_idx) + len(self.bounded_idx)

    def _scale(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.box[self.bounded_idx]
        centre = 0.5 * (b[:, 0] + b[:, 1])
        half = 0.5 * (b[:, 1] - b[:, 0])
        return centre, half

    def transform(self, q: np.ndarray) -> np.ndarray:
        """Features of ``q`` (..., k) → (..., m)."""
        p, b = self.periodic_idx, self.bounded_idx
        centre, half = self._scale()
        qp = q[..., p]
        return np.concatenate([np.cos(qp), np.sin(qp), (q[..., b] - centre) / half], axis=-1)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """∂x/∂q (..., m, k)."""
        p, b = self.periodic_idx, self.bounded_idx
        n_p = len(p)
        _, half = self._scale()
        jac = np.zeros(q.shape[:-1] + (self.n_features, self.n_dims))
        qp = q[..., p]
        rows = np.arange(n_p)
        jac[..., rows, p] = -np.sin(qp)
        jac[..., n_p + rows, p] = np.cos(qp)
        jac[..., 2 * n_p + np.arange(len(b)), b] = 1.0 / half
        return jac

    def chain(self, q: np.ndarray, grad_x: np.ndarray) -> np.ndarray:
        """``(∂x/∂q)ᵀ grad_x``: gradient w.r.t. q (..., k) from the gradient w.r.t. x (..., m)."""
        p, b = self.periodic_idx, self.bounded_idx
        n_p = len(p)
        _, half = self._scale()
        out = np.zeros(q.shape[:-1] + (self.n_dims,))
        qp = q[..., p]
        out[..., p] = -np.sin(qp) * grad_x[..., :n_p] + np.cos(qp) * grad_x[..., n_p : 2 * n_p]
        out[..., b] = grad_x[..., 2 * n_p :] / half
        return out

    def to_casadi(self, q_sym):
        """The feature column (m × 1) of a CasADi column ``q_sym`` (k × 1)."""
        centre, half = self._scale()
        parts = [casadi.cos(q_sym[int(j)]) for j in self.periodic_idx]
        parts += [casadi.sin(q_sym[int(j)]) for j in self.periodic_idx]
        parts += [(q_sym[int(j)] - float(c)) / float(h) for j, c, h in zip(self.bounded_idx, centre, half)]
        return casadi.vertcat(*parts)

    def chain_to_casadi(self, q_sym, grad_x):
        """CasADi column (k × 1) ``(∂x/∂q)ᵀ grad_x`` for CasADi columns ``q_sym`` (k) and ``grad_x`` (m)."""
        n_p = len(self.periodic_idx)
        _, half = self._scale()
        out = [None] * self.n_dims
        for i, j in enumerate(self.periodic_idx):
            j = int(j)
            out[j] = -casadi.sin(q_sym[j]) * grad_x[i] + casadi.cos(q_sym[j]) * grad_x[n_p + i]
        for i, (j, h) in enumerate(zip(self.bounded_idx, half)):
            out[int(j)] = grad_x[2 * n_p + i] / float(h)
        return casadi.vertcat(*out)

    def cost(self) -> tuple[int, int]:
        """(arithmetic ops, transcendental calls) of ``transform`` + the chain rule back to q."""
        n_p, n_b = len(self.periodic_idx), len(self.bounded_idx)
        return 2 * n_b + 3 * n_p + n_b, 2 * n_p
