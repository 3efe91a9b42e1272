"""Repulsive safety torque on top of any controller (paper §IV-A, eq. 9–10)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array, checked_out


@dataclass
class SafetyOutput:
    """Everything the safety layer computed at ``(q, v)``; shapes broadcast over the batch."""

    torque: np.ndarray  # (..., n) after saturation
    unsaturated_torque: np.ndarray  # (..., n)
    forces: np.ndarray  # (..., P) repulsive force per pair (0 where inactive)
    active: np.ndarray  # (..., P) bool, d < d0
    distances: np.ndarray  # (..., P)
    distance_rates: np.ndarray  # (..., P) ḋ = J v


#: Largest gains accepted (units of the pair: m or rad). Beyond them the spring is a typo, and the
#: products of eq. 9 could overflow.
GAIN_BOUNDS = {"d0": 1e3, "ke": 1e9, "kv": 1e9}
#: Each of the spring and damper terms of one pair is clipped to this (N or N·m; a float too); far above
#: any actuator, so only a damaged model or an absurd velocity ever reaches it, and the torque's
#: direction then still comes out finite.
FORCE_BOUND = 1e30


def _per_pair(value, n_pairs: int, name: str) -> np.ndarray:
    arr = as_finite_array(value, name)
    arr = np.broadcast_to(arr, (n_pairs,)).copy() if arr.ndim == 0 else arr
    if arr.shape != (n_pairs,):
        raise InputError(f"{name} must be a scalar or one value per pair ({n_pairs}), got shape {arr.shape}")
    check_gain(arr, name)
    return arr


def check_gain(values: np.ndarray, name: str, pair_names=None) -> None:
    """``values`` of gain ``name`` (d0, ke or kv) are ≥ 0 and within :data:`GAIN_BOUNDS`."""
    bad = np.flatnonzero((values < 0) | (values > GAIN_BOUNDS[name]))
    if bad.size:
        k = int(bad[0])
        which = f" of pair {pair_names[k]!r}" if pair_names is not None else ""
        raise InputError(f"{name}{which} must be within [0, {GAIN_BOUNDS[name]:g}], got {float(values[k])!r}: a "
                         "negative d0 disables the pair, a negative ke or kv attracts the bodies, a huge one is a typo")


def torque_limits(limit, nq: int) -> np.ndarray | None:
    """A torque limit (``None``, a positive scalar or one value per joint) as (nq,) or ``None``."""
    if limit is None:
        return None
    arr = as_finite_array(limit, "torque_limit")
    arr = np.broadcast_to(arr, (nq,)).copy() if arr.ndim == 0 else arr
    if arr.shape != (nq,) or np.any(arr <= 0):
        raise InputError(f"torque_limit must be a positive scalar or one value per joint ({nq}), got {limit}")
    return arr


def repulsion(d, jac, v, d0, ke, kv) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``ḋ = J v``, the active pairs ``d < d0``, ``f = −ke (d − d0) − kv ḋ`` on them and
    ``τ = Jᵀ f`` (eq. 9–10), over any batch shape."""
    rate = np.einsum("...pn,...n->...p", jac, v)
    active = d < d0
    with np.errstate(over="ignore", invalid="ignore"):
        spring = np.minimum(-ke * (d - d0), FORCE_BOUND)
        damper = np.where(kv == 0, 0.0, np.clip(kv * rate, -FORCE_BOUND, FORCE_BOUND))
    forces = np.where(active, spring - damper, 0.0)
    tau = np.einsum("...pn,...p->...n", jac, forces)
    return rate, active, forces, tau


def saturate(tau: np.ndarray, limit: np.ndarray | None) -> np.ndarray:
    """Scale ``tau`` by one factor ≤ 1 so that every |τ_j| ≤ limit_j (direction kept)."""
    if limit is None:
        return tau
    ratio = np.max(np.abs(tau) / limit, axis=-1, keepdims=True)
    return tau / np.maximum(ratio, 1.0)


def joint_velocities(model, q: np.ndarray, v) -> np.ndarray:
    """``v`` (..., n) checked finite and broadcastable against the batch of ``q``."""
    v = as_finite_array(v, "v", model.nq)
    try:
        np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    except ValueError:
        raise InputError(f"q {q.shape} and v {v.shape} must have broadcastable batch shapes "
                         "(one v per configuration)") from None
    return v


def spring_torque(evaluator, q, v, d0, ke, kv, limit, *, out: np.ndarray | None = None) -> np.ndarray:
    """The saturated safety torque at ``(q, v)`` from ``evaluator.evaluate`` (distances and
    Jacobians) and the gains: the numpy form of the generated ``<p>_safety_torque``."""
    model = evaluator.model
    q = model.robot_q(q)
    v = joint_velocities(model, q, v)
    result = evaluator.evaluate(q)
    tau = saturate(repulsion(result.distances, result.jacobians, v, d0, ke, kv)[3],
                   torque_limits(limit, model.nq))
    if out is None:
        return tau
    checked_out(out, tau.shape, "out")[...] = tau
    return out


class SafetyController:
    """``τ = Σ_k J_kᵀ f_k`` with ``f_k = −ke (d_k − d0) − kv ḋ_k`` for pairs with ``d_k < d0`` (eq. 9–10).

    Gains default to the model's per-pair values from its config (metres for capsule pairs,
    radians for joint-space pairs). ``torque_limit`` (scalar or per joint, N·m) saturates the total
    torque by one common factor, so its direction is kept. With the model's own gains and limit,
    :meth:`torque` runs the model's backend's safety torque (the compiled ``<p>_safety_torque`` on
    the C backend); other gains combine the backend's distances and Jacobians in numpy.
    """

    def __init__(self, model, *, d0=None, ke=None, kv=None, torque_limit=None):
        self.model = model
        n_pairs = len(model.pair_names)
        self.d0 = _per_pair(model.gains.d0 if d0 is None else d0, n_pairs, "d0")
        self.ke = _per_pair(model.gains.ke if ke is None else ke, n_pairs, "ke")
        self.kv = _per_pair(model.gains.kv if kv is None else kv, n_pairs, "kv")
        self.torque_limit = torque_limits(model.torque_limit if torque_limit is None else torque_limit, model.nq)
        model_limit = torque_limits(model.torque_limit, model.nq)
        self._model_gains = (
            hasattr(model, "safety_torque")
            and all(np.array_equal(mine, theirs) for mine, theirs in
                    ((self.d0, model.gains.d0), (self.ke, model.gains.ke), (self.kv, model.gains.kv)))
            and (self.torque_limit is None) == (model_limit is None)
            and (self.torque_limit is None or np.array_equal(self.torque_limit, model_limit))
        )

    def compute(self, q, v) -> SafetyOutput:
        """The safety torque and its parts at ``(q, v)``, both (..., n)."""
        q = self.model.robot_q(q)
        v = joint_velocities(self.model, q, v)
        result = self.model.evaluate(q)
        d = result.distances
        rate, active, forces, tau = repulsion(d, result.jacobians, v, self.d0, self.ke, self.kv)
        return SafetyOutput(self.saturate(tau), tau, forces, active, d, rate)

    def torque(self, q, v, *, out: np.ndarray | None = None) -> np.ndarray:
        """The (saturated) safety torque (..., n) to add to the controller's torque; ``out``: a
        float64 array of that shape to fill and return (control loops)."""
        if self._model_gains:
            return self.model.safety_torque(q, v, out=out)
        tau = self.compute(q, v).torque
        if out is None:
            return tau
        checked_out(out, tau.shape, "out")[...] = tau
        return out

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """Scale ``tau`` by one factor ≤ 1 so that every |τ_j| ≤ limit_j (direction kept)."""
        return saturate(tau, self.torque_limit)
