"""Repulsive safety torque on top of any controller (paper §IV-A, eq. 9–10)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array


@dataclass
class SafetyOutput:
    """Everything the safety layer computed at ``(q, v)``; shapes broadcast over the batch."""

    torque: np.ndarray  # (..., n) after saturation
    unsaturated_torque: np.ndarray  # (..., n)
    forces: np.ndarray  # (..., P) repulsive force per pair (0 where inactive)
    active: np.ndarray  # (..., P) bool, d < d0
    distances: np.ndarray  # (..., P)
    distance_rates: np.ndarray  # (..., P) ḋ = J v


def _per_pair(value, n_pairs: int, name: str) -> np.ndarray:
    arr = as_finite_array(value, name)
    arr = np.broadcast_to(arr, (n_pairs,)).copy() if arr.ndim == 0 else arr
    if arr.shape != (n_pairs,):
        raise InputError(f"{name} must be a scalar or one value per pair ({n_pairs}), got shape {arr.shape}")
    return arr


class SafetyController:
    """``τ = Σ_k J_kᵀ f_k`` with ``f_k = −ke (d_k − d0) − kv ḋ_k`` for pairs with ``d_k < d0`` (eq. 9–10).

    Gains default to the model's per-pair values from its config (metres for capsule pairs,
    radians for joint-space pairs). ``torque_limit`` (scalar or per joint, N·m) saturates the total
    torque by one common factor, so its direction is kept.
    """

    def __init__(self, model, *, d0=None, ke=None, kv=None, torque_limit=None):
        self.model = model
        n_pairs = len(model.pair_names)
        self.d0 = _per_pair(model.gains.d0 if d0 is None else d0, n_pairs, "d0")
        self.ke = _per_pair(model.gains.ke if ke is None else ke, n_pairs, "ke")
        self.kv = _per_pair(model.gains.kv if kv is None else kv, n_pairs, "kv")
        if np.any(self.ke < 0) or np.any(self.kv < 0):
            raise InputError("ke and kv must be ≥ 0 (a negative gain would attract the bodies)")
        limit = model.torque_limit if torque_limit is None else torque_limit
        if limit is None:
            self.torque_limit = None
        else:
            limit = as_finite_array(limit, "torque_limit")
            self.torque_limit = np.broadcast_to(limit, (model.nq,)).copy() if limit.ndim == 0 else limit
            if self.torque_limit.shape != (model.nq,) or np.any(self.torque_limit <= 0):
                raise InputError(
                    f"torque_limit must be a positive scalar or one value per joint ({model.nq}), got {limit}"
                )

    def compute(self, q, v) -> SafetyOutput:
        """The safety torque and its parts at ``(q, v)``, both (..., n)."""
        q = self.model.robot_q(q)
        v = as_finite_array(v, "v", self.model.nq)
        result = self.model.evaluate(q)
        d, jac = result.distances, result.jacobians
        rate = np.einsum("...pn,...n->...p", jac, v)
        active = d < self.d0
        forces = np.where(active, -self.ke * (d - self.d0) - self.kv * rate, 0.0)
        tau = np.einsum("...pn,...p->...n", jac, forces)
        return SafetyOutput(self.saturate(tau), tau, forces, active, d, rate)

    def torque(self, q, v) -> np.ndarray:
        """The (saturated) safety torque (..., n) to add to the controller's torque."""
        return self.compute(q, v).torque

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """Scale ``tau`` by one factor ≤ 1 so that every |τ_j| ≤ limit_j (direction kept)."""
        if self.torque_limit is None:
            return tau
        ratio = np.max(np.abs(tau) / self.torque_limit, axis=-1, keepdims=True)
        return tau / np.maximum(ratio, 1.0)
