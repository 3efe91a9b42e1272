"""Inverse kinematics of foot positions: damped least squares per leg, warm-started along a path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_collision.errors import InputError, RobotError


@dataclass
class IKResult:
    """Joint trajectory ``q`` (T, n) reaching ``targets`` (T, F, 3); ``residual`` (T, F) in metres."""

    q: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray  # (T,) DLS iterations used at each sample

    @property
    def max_residual(self) -> float:
        return float(np.max(self.residual)) if self.residual.size else 0.0


def leg_joints(model: pin.Model, frame: str) -> np.ndarray:
    """Indices in ``q`` of the joints between the root and ``frame`` (the leg moving that foot)."""
    if not model.existFrame(frame):
        raise RobotError(f"the robot has no frame {frame!r}; use a foot frame such as 'FL_FOOT'")
    joint = model.frames[model.getFrameId(frame)].parentJoint
    chain = []
    while joint > 0:
        chain.append(model.joints[joint].idx_q)
        joint = model.parents[joint]
    return np.array(sorted(chain), dtype=int)


class FootIK:
    """Position IK of foot frames. Each foot moves only its own leg's joints (legs are independent).

    Damped least squares: ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` on the frame position error ``e`` (world).
    """

    def __init__(self, model: pin.Model, frames: list[str], *, damping: float = 1e-3, tol: float = 1e-7,
                 max_iter: int = 100, max_step: float = 0.2):
        self.model = model
        self.data = model.createData()
        self.frames = list(frames)
        self.frame_ids = [model.getFrameId(f) if model.existFrame(f) else None for f in self.frames]
        for f, fid in zip(self.frames, self.frame_ids):
            if fid is None:
                raise RobotError(f"the robot has no frame {f!r}; use a foot frame such as 'FL_FOOT'")
        self.legs = [leg_joints(model, f) for f in self.frames]
        seen = np.concatenate(self.legs)
        if len(np.unique(seen)) != len(seen):
            raise InputError(f"feet {self.frames} share joints; give feet of distinct legs")
        self.damping, self.tol, self.max_iter, self.max_step = damping, tol, max_iter, max_step

    def positions(self, q: np.ndarray) -> np.ndarray:
        """World positions (F, 3) of the feet at one configuration."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([self.data.oMf[fid].translation for fid in self.frame_ids])

    def solve(self, targets: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """One configuration reaching ``targets`` (F, 3), starting from ``q0``."""
        q = np.array(q0, dtype=float)
        lam2 = self.damping**2
        for it in range(self.max_iter):
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
            err = np.array([targets[i] - self.data.oMf[fid].translation for i, fid in enumerate(self.frame_ids)])
            if np.max(np.linalg.norm(err, axis=1)) < self.tol:
                return q, np.linalg.norm(err, axis=1), it
            for i, (fid, cols) in enumerate(zip(self.frame_ids, self.legs)):
                jac = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
                dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(3), err[i])
                norm = np.linalg.norm(dq)
                if norm > self.max_step:
                    dq *= self.max_step / norm
                q[cols] += dq
        err = targets - self.positions(q)
        return q, np.linalg.norm(err, axis=1), self.max_iter

    def trajectory(self, targets: np.ndarray, q0: np.ndarray) -> IKResult:
        """Solve along ``targets`` (T, F, 3), each sample warm-started from the previous solution."""
        targets = np.asarray(targets, dtype=float)
        if targets.ndim != 3 or targets.shape[1:] != (len(self.frames), 3):
            raise InputError(f"targets must have shape (T, {len(self.frames)}, 3), got {targets.shape}")
        q = np.array(q0, dtype=float)
        qs = np.empty((len(targets), self.model.nq))
        res = np.empty(targets.shape[:2])
        its = np.empty(len(targets), dtype=int)
        for t, target in enumerate(targets):
            q, res[t], its[t] = self.solve(target, q)
            qs[t] = q
        return IKResult(qs, res, its)
