"""The peer ``bench`` compares against: Pinocchio + coal with capsule geometries on the model's own
capsule pairs — what a user would write instead of this library (distances only, no Jacobians)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from hybrid_collision.codegen.capsule_terms import row_capsule


class CapsulePeer:
    """``pin.computeDistances`` over one coal ``Capsule`` per capsule of the model (same
    placement) and one collision pair per capsule row of the model, in its order."""

    def __init__(self, model) -> None:
        robot = model.robot
        self.model = robot.model
        self.geometry = pin.GeometryModel()
        ids: dict[tuple[str, int | None], int] = {}
        for pair in model.capsule_pairs:
            for body, index in ((pair.body_a, pair.index_a), (pair.body_b, pair.index_b)):
                if (body, index) in ids:
                    continue
                capsule = row_capsule(model.capsules, body, index, pair.name)
                frame_id = robot.body_frame_id(body)
                frame = self.model.frames[frame_id]
                rotation, center = capsule.frame()
                placement = frame.placement * pin.SE3(rotation, center)
                shape = coal.Capsule(capsule.radius, capsule.length)  # coal: full length of the segment
                label = body if index is None else f"{body}#{index}"
                ids[body, index] = self.geometry.addGeometryObject(
                    pin.GeometryObject(f"{label}_capsule", frame.parentJoint, frame_id, placement, shape))
            self.geometry.addCollisionPair(pin.CollisionPair(ids[pair.body_a, pair.index_a],
                                                             ids[pair.body_b, pair.index_b]))
        self.data = self.model.createData()
        self.geometry_data = pin.GeometryData(self.geometry)
        self.n_pairs = len(model.capsule_pairs)

    def compute(self, q: np.ndarray) -> None:
        """``pin.computeDistances`` at one configuration (the timed call)."""
        pin.computeDistances(self.model, self.data, self.geometry, self.geometry_data, q)

    def __call__(self, q) -> np.ndarray:
        """Distances (P_capsule,) at one configuration ``q`` (n,), in the model's capsule-pair order."""
        self.compute(np.asarray(q, dtype=float))
        return np.array([r.min_distance for r in self.geometry_data.distanceResults])
