"""A robot on a stand: fixed base in the air, gravity on, torque-limited joints (paper §V-B).

Forward dynamics with Pinocchio's ABA, integrated by semi-implicit (symplectic) Euler:
``v ← v + dt · aba(q, v, τ)``, then ``q ← q + dt · v``. There is no contact model: without a
safety layer, colliding bodies pass through each other (the ground truth counts those steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array

#: Peak joint torque of the Solo actuator module (Grimminger et al. 2020), N·m. The URDF says 1000.
SOLO_TORQUE_LIMIT = 2.7

#: Reflected rotor inertia of a Solo actuator, kg·m²: gear ratio 9, rotor inertia ≈ 4.5e-6 kg·m².
#: example-robot-data's Solo12 sets no armature; this value is opt-in (``Stand(armature=...)``).
SOLO_ARMATURE = 9.0**2 * 4.5e-6


def _per_joint(value, n: int, name: str) -> np.ndarray:
    arr = as_finite_array(value, name)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(f"{name} must be a scalar or one value per joint ({n}), got shape {arr.shape}")
    return arr


@dataclass
class StandState:
    """Joint positions and velocities (n,)."""

    q: np.ndarray
    v: np.ndarray


class Stand:
    """Fixed-base forward dynamics with a per-joint torque limit.

    ``model`` is a fixed-base ``pinocchio.Model`` (e.g. ``hc.load_robot("solo12").model``); it is
    copied, so setting ``armature`` here does not change the caller's model.
    """

    def __init__(self, model: pin.Model, *, dt: float = 1e-3, torque_limit=SOLO_TORQUE_LIMIT, armature=0.0):
        if not (np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive number of seconds, got {dt}")
        self.model = pin.Model(model)
        self.dt = float(dt)
        n = self.model.nv
        if self.model.nq != n:
            raise InputError("the stand needs a model with one configuration per velocity (revolute/prismatic joints)")
        self.torque_limit = _per_joint(torque_limit, n, "torque_limit")
        if np.any(self.torque_limit <= 0):
            raise InputError(f"torque_limit must be positive, got {self.torque_limit}")
        arm = _per_joint(armature, n, "armature")
        if np.any(arm < 0):
            raise InputError(f"armature must be ≥ 0 kg·m², got {arm}")
        self.model.armature = arm
        self.data = self.model.createData()

    @property
    def nq(self) -> int:
        return self.model.nq

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """Clip each joint torque to ±limit independently (what a motor driver does)."""
        return np.clip(tau, -self.torque_limit, self.torque_limit)

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations ``aba(q, v, τ)`` under gravity (τ is applied as given)."""
        return np.array(pin.aba(self.model, self.data, q, v, tau))

    def step(self, state: StandState, tau: np.ndarray) -> tuple[StandState, np.ndarray]:
        """One semi-implicit Euler step with the saturated torque; returns (new state, applied τ)."""
        applied = self.saturate(tau)
        a = self.acceleration(state.q, state.v, applied)
        v = state.v + self.dt * a
        q = state.q + self.dt * v
        return StandState(q, v), applied

    def energy(self, state: StandState) -> float:
        """Kinetic + gravitational potential energy (J), for integrator checks."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, state.q, state.v)
        potential = pin.computePotentialEnergy(self.model, self.data, state.q)
        return float(kinetic + potential)
