"""Reference motions of paper §V-B: feet on horizontal ellipses, tracked through inverse kinematics.

* ``crossing-feet``: the two front feet on mirrored ellipses in the horizontal (x, y) plane that
  overlap across the body's mid-plane, so the front lower legs collide (capsule pairs).
* ``shoulder``: the front-left foot on an ellipse close to the body plane, under the body, so that
  the upper leg swings into the base (the joint-space shoulder pair base_link:FL_UPPER_LEG).

The parameters were tuned so that the references really are in mesh collision for part of each
period (the no-safety runs show it), are reachable (IK residual reported), and do not collide in
pairs that the Solo12 model does not hold (e.g. base vs lower leg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_collision.errors import InputError
from hybrid_collision.simulation.ik import FootIK

#: Solo12 standing posture with bent knees: front legs (HFE, KFE) = (0.8, −1.6), hind (−0.8, 1.6).
SOLO12_NOMINAL = (0.0, 0.8, -1.6, 0.0, 0.8, -1.6, 0.0, -0.8, 1.6, 0.0, -0.8, 1.6)


@dataclass(frozen=True)
class FootEllipse:
    """``p(t) = center + a cos(θ) e_x + b sin(θ) e_y`` with ``θ = direction · 2π t / period + phase``."""

    frame: str
    center: tuple[float, float, float]
    a: float  # semi-axis along world x (m)
    b: float  # semi-axis along world y (m)
    phase: float = 0.0
    direction: float = 1.0

    def position(self, t: np.ndarray, period: float) -> np.ndarray:
        theta = self.direction * 2.0 * np.pi * np.asarray(t, dtype=float)[..., None] / period + self.phase
        c = np.asarray(self.center, dtype=float)
        return c + np.concatenate(
            [self.a * np.cos(theta), self.b * np.sin(theta), np.zeros_like(theta)], axis=-1
        )


@dataclass(frozen=True)
class Motion:
    """Feet on ellipses (the other joints hold ``q_nominal``) for ``periods`` periods."""

    name: str
    feet: tuple[FootEllipse, ...]
    period: float = 1.5
    periods: float = 2.0
    q_nominal: tuple[float, ...] = SOLO12_NOMINAL
    description: str = ""

    @property
    def duration(self) -> float:
        return self.period * self.periods


@dataclass
class Reference:
    """A joint reference sampled every ``dt``: ``t`` (T,), ``q``/``v`` (T, n), feet (T, F, 3)."""

    motion: Motion
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    foot_frames: list[str]
    foot_targets: np.ndarray  # what the motion asks for
    foot_positions: np.ndarray  # what the IK reached (forward kinematics of q)
    ik_residual: np.ndarray  # (T, F) m

    @property
    def max_ik_residual(self) -> float:
        return float(np.max(self.ik_residual))


MOTIONS: dict[str, Motion] = {
    "crossing-feet": Motion(
        name="crossing-feet",
        feet=(
            FootEllipse("FL_FOOT", (0.20, 0.085, -0.22), a=0.06, b=0.09, phase=np.pi / 2, direction=1.0),
            FootEllipse("FR_FOOT", (0.20, -0.085, -0.22), a=0.06, b=-0.09, phase=np.pi / 2, direction=1.0),
        ),
        description="front feet on mirrored horizontal ellipses overlapping across the mid-plane",
    ),
    "shoulder": Motion(
        name="shoulder",
        feet=(FootEllipse("FL_FOOT", (0.20, 0.0, -0.10), a=0.06, b=0.11, phase=np.pi / 2, direction=1.0),),
        description="front-left foot on a horizontal ellipse close to the body plane, under the body",
    ),
}


def get_motion(motion: str | Motion) -> Motion:
    """A built-in motion by name, or the given :class:`Motion`."""
    if isinstance(motion, Motion):
        return motion
    if motion not in MOTIONS:
        raise InputError(f"unknown motion {motion!r}; choose one of: {', '.join(MOTIONS)}")
    return MOTIONS[motion]


def make_reference(model: pin.Model, motion: str | Motion, *, dt: float = 1e-3, duration: float | None = None,
                   ik: FootIK | None = None) -> Reference:
    """Sample the motion every ``dt``, solve the IK (warm-started), differentiate for ``v``.

    ``v`` is the central finite difference of ``q`` (one-sided at both ends).
    """
    motion = get_motion(motion)
    duration = motion.duration if duration is None else float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration}")
    n_steps = int(round(duration / dt))
    t = np.arange(n_steps + 1) * dt
    frames = [foot.frame for foot in motion.feet]
    q_nominal = np.asarray(motion.q_nominal, dtype=float)
    if q_nominal.shape != (model.nq,):
        raise InputError(f"motion {motion.name!r} has a nominal posture of {q_nominal.size} joints, the robot {model.nq}")
    ik = FootIK(model, frames) if ik is None else ik
    targets = np.stack([foot.position(t, motion.period) for foot in motion.feet], axis=1)
    sol = ik.trajectory(targets, q_nominal)
    v = np.gradient(sol.q, dt, axis=0)
    reached = np.array([ik.positions(q) for q in sol.q])
    return Reference(motion, t, sol.q, v, frames, targets, reached, sol.residual)
