"""All capsule pairs of a robot: distances and Jacobians at q (paper §II, eq. 2–3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.kinematics import frames_and_jacobians, point_jacobian
from hybrid_collision.capsules.segment import capsule_distance
from hybrid_collision.result import CollisionResult


@dataclass(frozen=True)
class CapsulePair:
    """Two bodies (link names) whose capsules are checked against each other."""

    body_a: str
    body_b: str

    @property
    def name(self) -> str:
        return f"{self.body_a}:{self.body_b}"


class CapsuleModel:
    """Distances ``d = ‖s_b − s_a‖ − r_a − r_b`` and Jacobians ``J = nᵀ (J_pb − J_pa)`` (eq. 3)
    of every capsule pair, with ``n`` the unit normal from A to B (so ``J v = ḋ``, also for d < 0)."""

    def __init__(self, robot, pairs: list[CapsulePair], capsules: dict[str, Capsule]):
        self.robot = robot
        self.pairs = list(pairs)
        self.capsules = dict(capsules)
        self.bodies = sorted({b for p in self.pairs for b in (p.body_a, p.body_b)}, key=self._body_order)
        missing = [b for b in self.bodies if b not in self.capsules]
        if missing:
            from hybrid_collision.errors import ConfigError

            raise ConfigError(f"no capsule for bodies {missing}; fit them or give them in the config")
        self.frame_ids = [robot.body_frame_id(b) for b in self.bodies]
        index = {b: i for i, b in enumerate(self.bodies)}
        self._ia = np.array([index[p.body_a] for p in self.pairs], dtype=int)
        self._ib = np.array([index[p.body_b] for p in self.pairs], dtype=int)
        self._a = np.array([self.capsules[b].a for b in self.bodies]).reshape(-1, 3)
        self._b = np.array([self.capsules[b].b for b in self.bodies]).reshape(-1, 3)
        self._r = np.array([self.capsules[b].radius for b in self.bodies])
        self._data = robot.model.createData()

    def _body_order(self, body: str) -> int:
        return self.robot.body_frame_id(body)

    @property
    def pair_names(self) -> list[str]:
        return [p.name for p in self.pairs]

    def evaluate(self, q, jacobians: bool = True) -> CollisionResult:
        """Distances (..., P) and, if asked, Jacobians (..., P, n) at ``q`` (..., n) or (..., nq)."""
        q = self.robot.actuated_q(q)
        batch_shape = q.shape[:-1]
        flat = q.reshape(-1, q.shape[-1])
        rot, pos, jac = frames_and_jacobians(self.robot.model, self._data, flat, self.frame_ids, jacobians)
        # capsule endpoints in the world: (B, F, 3)
        end_a = np.einsum("bfij,fj->bfi", rot, self._a) + pos
        end_b = np.einsum("bfij,fj->bfi", rot, self._b) + pos
        ia, ib = self._ia, self._ib
        res = capsule_distance(end_a[:, ia], end_b[:, ia], self._r[ia], end_a[:, ib], end_b[:, ib], self._r[ib])
        n = self.robot.nq
        if jacobians:
            jpa = point_jacobian(jac[:, ia], pos[:, ia], res.point_a)
            jpb = point_jacobian(jac[:, ib], pos[:, ib], res.point_b)
            jd = np.einsum("bpi,bpin->bpn", res.normal, jpb - jpa)
        else:
            jd = np.zeros(res.distance.shape + (n,))
        return CollisionResult(
            distances=res.distance.reshape(batch_shape + (len(self.pairs),)),
            jacobians=jd.reshape(batch_shape + (len(self.pairs), n)),
            pair_names=self.pair_names,
            units=["m"] * len(self.pairs),
        )
