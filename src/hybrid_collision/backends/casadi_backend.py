"""CasADi's own evaluation of the model's generated functions: the C backend's graph, no compiler."""

from __future__ import annotations

import casadi as ca
import numpy as np

from hybrid_collision.backends.outputs import BatchOutputs
from hybrid_collision.batching import available_cores, run_chunks
from hybrid_collision.controller import joint_velocities
from hybrid_collision.result import CollisionResult
from hybrid_collision.validation import checked_out

#: Configurations per mapped CasADi call at most.
MAP_SIZE = 256
_MAPS_KEPT = 16


class CasadiBackend:
    """``distances``, ``distances_only`` and ``safety_torque`` of
    :func:`~hybrid_collision.codegen.model_function.build_model_functions` evaluated by CasADi's
    virtual machine; batches through ``Function.map`` on every core."""

    backend = "casadi"

    def __init__(self, model) -> None:
        from hybrid_collision.codegen.model_function import build_model_functions

        self.model = model
        self._functions = build_model_functions(model).as_dict()
        self._threads = available_cores()
        self._maps: dict[tuple[str, int], ca.Function] = {}
        self._names = list(model.pair_names)
        self._units = list(model.units)
        self._p = len(self._names)

    def _mapped(self, name: str, m: int) -> ca.Function:
        """``name`` mapped over ``m`` configurations (kept for the last few sizes asked)."""
        key = (name, m)
        fn = self._maps.get(key)
        if fn is None:
            base = self._functions[name]
            fn = base if m == 1 else (base.map(m, "thread", self._threads) if self._threads > 1 else base.map(m))
            if len(self._maps) >= _MAPS_KEPT:
                self._maps.pop(next(iter(self._maps)))
            self._maps[key] = fn
        return fn

    def _run(self, name: str, inputs: list[np.ndarray], start: int, stop: int) -> list[np.ndarray]:
        """Outputs of ``name`` on rows ``start:stop`` of the (N, k) inputs, each (rows, ...)."""
        m = stop - start
        outs = self._mapped(name, m)(*[np.ascontiguousarray(x[start:stop].T) for x in inputs])
        outs = outs if isinstance(outs, (tuple, list)) else [outs]
        result = []
        for o in outs:
            a = np.asarray(o)  # (rows, m * cols): one (rows, cols) block per configuration
            rows, cols = a.shape[0], a.shape[1] // m
            a = a.reshape(rows, m, cols).transpose(1, 0, 2)
            result.append(a[..., 0] if cols == 1 else a)
        return result

    def evaluate(self, q, jacobians: bool = True, *, out: CollisionResult | None = None) -> CollisionResult:
        q = self.model.robot_q(q)
        target = BatchOutputs(q.shape[:-1], self._p, self.model.nq, jacobians, out)
        flat = q.reshape(-1, q.shape[-1])
        name = "distances" if jacobians else "distances_only"

        def block(start: int, stop: int) -> int:
            for s in range(start, stop, MAP_SIZE):
                e = min(stop, s + MAP_SIZE)
                outs = self._run(name, [flat], s, e)
                target.write(s, e, outs[0], outs[1] if jacobians else None)
            return 0

        run_chunks(len(flat), block)
        return target.result(self._names, self._units)

    def torque(self, q, v, *, out: np.ndarray | None = None) -> np.ndarray:
        q = self.model.robot_q(q)
        v = joint_velocities(self.model, q, v)
        batch = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
        nq = self.model.nq
        q2 = np.broadcast_to(q, batch + (nq,)).reshape(-1, nq)
        v2 = np.broadcast_to(v, batch + (nq,)).reshape(-1, nq)
        tau = np.empty((len(q2), nq)) if out is None else checked_out(out, batch + (nq,), "out").reshape(-1, nq)
        for s in range(0, len(q2), MAP_SIZE):
            e = min(len(q2), s + MAP_SIZE)
            tau[s:e] = self._run("safety_torque", [q2, v2], s, e)[0]
        return out if out is not None else tau.reshape(batch + (nq,))
