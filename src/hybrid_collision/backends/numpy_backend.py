"""The reference backend: every pair evaluated with numpy and Pinocchio, batches in chunks."""

from __future__ import annotations

import numpy as np

from hybrid_collision.backends.outputs import BatchOutputs
from hybrid_collision.batching import run_chunks
from hybrid_collision.result import CollisionResult

#: Configurations per chunk of the numpy path (its intermediates take ~40 KB per configuration).
NUMPY_CHUNK = 1024


class NumpyBackend:
    """Capsule pairs by :class:`~hybrid_collision.capsules.model.CapsuleModel` (eq. 2–3), learned
    pairs by their approximators' ``predict_and_gradient`` (eq. 7 approximated). No compiler,
    no code generation: the reference the other backends are checked against."""

    backend = "numpy"

    def __init__(self, model) -> None:
        self.model = model
        self._names = list(model.pair_names)
        self._units = list(model.units)

    def _block(self, q: np.ndarray, jacobians: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Distances (B, P) and Jacobians (B, P, n) of the configurations ``q`` (B, n)."""
        model = self.model
        parts_d, parts_j = [], []
        if model.capsule_model is not None:
            caps = model.capsule_model.evaluate(q, jacobians=jacobians)
            parts_d.append(caps.distances)
            parts_j.append(caps.jacobians)
        for pair in model.learned_pairs:
            q_r = q[:, pair.indices] * pair.signs
            if jacobians:
                d, grad = pair.approximator.predict_and_gradient(q_r)
                row = np.zeros((len(q), 1, model.nq))
                row[:, 0, pair.indices] = grad * pair.signs
                parts_j.append(row)
            else:
                d = pair.approximator.predict(q_r)
            parts_d.append(np.asarray(d).reshape(len(q), 1))
        d = np.concatenate(parts_d, axis=-1)
        return d, (np.concatenate(parts_j, axis=-2) if jacobians else None)

    def evaluate(self, q, jacobians: bool = True, *, out: CollisionResult | None = None) -> CollisionResult:
        q = self.model.robot_q(q)
        target = BatchOutputs(q.shape[:-1], len(self._names), self.model.nq, jacobians, out)
        flat = q.reshape(-1, q.shape[-1])

        def block(start: int, stop: int) -> int:
            d, jac = self._block(flat[start:stop], jacobians)
            target.write(start, stop, d, jac)
            return 0

        run_chunks(len(flat), block, chunk=NUMPY_CHUNK)
        return target.result(self._names, self._units)

    def torque(self, q, v, *, out: np.ndarray | None = None) -> np.ndarray:
        from hybrid_collision.controller import spring_torque

        gains = self.model.gains
        return spring_torque(self, q, v, gains.d0, gains.ke, gains.kv, self.model.torque_limit, out=out)
