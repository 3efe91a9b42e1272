"""Batched frame placements and world-aligned frame Jacobians with Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def frames_and_jacobians(
    model: pin.Model, data: pin.Data, q: np.ndarray, frame_ids: list[int], jacobians: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """For ``q`` (B, n): rotations (B, F, 3, 3), translations (B, F, 3) and, if asked,
    LOCAL_WORLD_ALIGNED Jacobians (B, F, 6, n) (rows 0:3 linear at the frame origin, 3:6 angular)."""
    batch, n_frames = q.shape[0], len(frame_ids)
    rot = np.empty((batch, n_frames, 3, 3))
    pos = np.empty((batch, n_frames, 3))
    jac = np.empty((batch, n_frames, 6, model.nv)) if jacobians else None
    for i in range(batch):
        if jacobians:
            pin.computeJointJacobians(model, data, q[i])
        else:
            pin.forwardKinematics(model, data, q[i])
        pin.updateFramePlacements(model, data)
        for f, frame in enumerate(frame_ids):
            placement = data.oMf[frame]
            rot[i, f] = placement.rotation
            pos[i, f] = placement.translation
            if jacobians:
                jac[i, f] = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return rot, pos, jac


def point_jacobian(jac_frame: np.ndarray, frame_origin: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Jacobian (..., 3, n) of a point rigidly attached to a frame (eq. 2): J_t − [p − o]× J_R."""
    r = point - frame_origin
    jt, jr = jac_frame[..., :3, :], jac_frame[..., 3:, :]
    # [r]× J_R, row by row: (r × col) for every column of J_R
    cross = np.stack(
        [
            r[..., 1, None] * jr[..., 2, :] - r[..., 2, None] * jr[..., 1, :],
            r[..., 2, None] * jr[..., 0, :] - r[..., 0, None] * jr[..., 2, :],
            r[..., 0, None] * jr[..., 1, :] - r[..., 1, None] * jr[..., 0, :],
        ],
        axis=-2,
    )
    return jt - cross
