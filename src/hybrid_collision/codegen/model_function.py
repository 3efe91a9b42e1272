"""The whole hybrid model as CasADi SX functions (paper §IV-B): ``distances`` q → (d[P], J[P × n]),
``distances_only`` q → d[P] (the same graph without the Jacobian) and ``safety_torque`` (q, v) → τ[n] (eq. 9–10, with the model's gains and torque limit).

One graph: forward kinematics (:class:`SymbolicKinematics`, each placement built once and
shared), capsule pairs (:mod:`~hybrid_collision.codegen.capsule_terms`: shared segment kernel,
one square root per pair, analytic Jacobian with the witness parameters held fixed), learned
pairs (the approximators' ``to_casadi`` / ``gradient_to_casadi`` on ``signs · q[indices]``, their
row non-zero only in the pair's joint columns), then the torque.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hybrid_collision.codegen.capsule_terms import JointMoments, capsule_pair_terms, row_capsule, symbolic_capsule
from hybrid_collision.codegen.casadi_ops import CasadiOps
from hybrid_collision.codegen.kinematics import SymbolicKinematics
from hybrid_collision.controller import FORCE_BOUND
from hybrid_collision.errors import ConfigError


@dataclass
class ModelFunctions:
    """The CasADi functions of one model and what the C side needs to know about them."""

    distances: ca.Function
    distances_only: ca.Function
    safety_torque: ca.Function
    pair_names: list[str]
    units: list[str]
    nq: int
    info: dict = field(default_factory=dict)

    def as_dict(self) -> dict[str, ca.Function]:
        """``{"distances": ..., "distances_only": ..., "safety_torque": ...}`` for :func:`emit_c`."""
        return {"distances": self.distances, "distances_only": self.distances_only,
                "safety_torque": self.safety_torque}


def _odd_trig_shared(expr: ca.SX, inputs: list[ca.SX]) -> ca.SX:
    """Rebuild ``expr`` with ``sin(−x) → −sin(x)`` (and ``tan``, ``tanh``, ``asin``, ``atan``
    likewise), so a mirrored joint's ``sin`` is the kinematics' own ``sin(q_j)`` node and CSE
    shares it (CasADi already folds ``cos(−x)`` to ``cos(x)``)."""
    f = ca.Function("replay", inputs, [expr], {"live_variables": False})
    work: dict[int, ca.SX] = {}
    out = ca.SX(expr.sparsity())
    odd = {ca.OP_SIN, ca.OP_TAN, ca.OP_TANH, ca.OP_ASIN, ca.OP_ATAN}
    nz_out = []
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins = list(f.instruction_input(k))
        outs = list(f.instruction_output(k))
        if op == ca.OP_INPUT:
            work[outs[0]] = inputs[ins[0]].nz[ins[1]]
        elif op == ca.OP_CONST:
            work[outs[0]] = ca.SX(f.instruction_constant(k))
        elif op == ca.OP_OUTPUT:
            nz_out.append((outs[1], work[ins[0]]))
        elif len(ins) == 1 or op in odd:
            x = work[ins[0]]
            if op in odd and x.is_op(ca.OP_NEG):
                work[outs[0]] = -ca.SX.unary(op, x.dep(0))
            else:
                work[outs[0]] = ca.SX.unary(op, x)
        else:
            work[outs[0]] = ca.SX.binary(op, work[ins[0]], work[ins[1]])
    for nz, value in nz_out:
        out.nz[nz] = value
    return out


def learned_pair_terms(pair, q: ca.SX, nq: int) -> tuple[ca.SX, ca.SX]:
    """Distance ``f(signs · q[indices])`` and its row (1 × n): ``signs · ∇f`` in the pair's joint
    columns, structural zeros elsewhere (eq. 7 approximated)."""
    indices = [int(i) for i in np.asarray(pair.indices).ravel()]
    signs = [float(s) for s in np.asarray(pair.signs).ravel()]
    if len(indices) != len(signs) or any(s not in (1.0, -1.0) for s in signs):
        raise ConfigError(f"learned pair {pair.name!r}: signs must be ±1, one per joint, got {signs}")
    if any(not 0 <= i < nq for i in indices):
        raise ConfigError(f"learned pair {pair.name!r}: joint indices {indices} outside [0, {nq})")
    q_r = ca.vertcat(*[q[i] if s > 0 else -q[i] for i, s in zip(indices, signs)])
    approx = pair.approximator
    if not hasattr(approx, "to_casadi") or not hasattr(approx, "gradient_to_casadi"):
        raise ConfigError(
            f"learned pair {pair.name!r}: approximator {type(approx).__name__} has no to_casadi / "
            "gradient_to_casadi, so it cannot be generated as C"
        )
    d = ca.SX(approx.to_casadi(q_r))
    grad = ca.SX(approx.gradient_to_casadi(q_r))
    if d.numel() != 1 or grad.numel() != len(indices):
        raise ConfigError(f"learned pair {pair.name!r}: to_casadi must give a scalar and a {len(indices)}-gradient")
    both = _odd_trig_shared(ca.vertcat(d, ca.vec(grad)), [q])
    row = ca.SX(1, nq)
    for k, (i, s) in enumerate(zip(indices, signs)):
        row[0, i] = both[1 + k] if s > 0 else -both[1 + k]
    return both[0], row


def _torque_limit(model) -> np.ndarray | None:
    limit = getattr(model, "torque_limit", None)
    if limit is None:
        return None
    arr = np.broadcast_to(np.asarray(limit, dtype=float), (model.nq,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"torque_limit must be positive and finite, got {limit!r}")
    return arr


def safety_torque_expr(d: ca.SX, jac: ca.SX, v: ca.SX, gains, limit: np.ndarray | None) -> ca.SX:
    """``τ = Σ_k J_kᵀ f_k``, ``f_k = −ke (d_k − d0) − kv J_k v`` where ``d_k < d0``, else 0
    (eq. 9–10; each term clipped to ``FORCE_BOUND`` as in :func:`~hybrid_collision.controller.repulsion`);
    then one common factor ``1 / max(1, max_j |τ_j| / limit_j)`` (direction kept)."""
    d0 = np.asarray(gains.d0, dtype=float)
    ke = np.asarray(gains.ke, dtype=float)
    kv = np.asarray(gains.kv, dtype=float)
    forces = []
    for k in range(d.numel()):
        f = ca.fmin(-ke[k] * (d[k] - d0[k]), FORCE_BOUND)
        if kv[k] != 0.0:
            f = f - ca.fmin(ca.fmax(kv[k] * ca.mtimes(jac[k, :], v), -FORCE_BOUND), FORCE_BOUND)
        forces.append(ca.if_else(d[k] < d0[k], f, 0.0))
    tau = ca.mtimes(jac.T, ca.vertcat(*forces))
    if limit is None:
        return tau
    ratio = ca.SX(1.0)
    for j in range(tau.numel()):
        if tau.sparsity().has_nz(j, 0):
            ratio = ca.fmax(ratio, ca.fabs(tau[j]) * (1.0 / limit[j]))
    return tau * (1.0 / ratio)


def build_model_functions(model) -> ModelFunctions:
    """CasADi SX functions ``distances`` and ``safety_torque`` of a :class:`HybridCollisionModel`."""
    nq = int(model.nq)
    kin = SymbolicKinematics(model.robot.model)
    q = kin.q
    ops = CasadiOps()
    moments = JointMoments(kin)
    distances, rows = [], []
    caps = {}
    for pair in model.capsule_pairs:
        for body, index in ((pair.body_a, pair.index_a), (pair.body_b, pair.index_b)):
            if (body, index) not in caps:
                caps[body, index] = symbolic_capsule(kin, model.robot.body_frame_id(body), body,
                                                     row_capsule(model.capsules, body, index, pair.name), ops)
        terms = capsule_pair_terms(kin, moments, caps[pair.body_a, pair.index_a], caps[pair.body_b, pair.index_b], ops)
        distances.append(terms.distance)
        rows.append(terms.jacobian)
    for pair in model.learned_pairs:
        d, row = learned_pair_terms(pair, q, nq)
        distances.append(d)
        rows.append(row)
    d = ca.vertcat(*distances)
    jac = ca.vertcat(*rows)
    v = ca.SX.sym("v", nq)
    tau = safety_torque_expr(d, jac, v, model.gains, _torque_limit(model))
    dist_fn = ca.Function("distances", [q], [d, jac], ["q"], ["d", "J"])
    only_fn = ca.Function("distances_only", [q], [d], ["q"], ["d"])
    torque_fn = ca.Function("safety_torque", [q, v], [tau], ["q", "v"], ["tau"])
    info = {
        "n_capsule_pairs": len(model.capsule_pairs),
        "n_learned_pairs": len(model.learned_pairs),
        "jacobian_nnz": int(jac.nnz()),
    }
    return ModelFunctions(dist_fn, only_fn, torque_fn, list(model.pair_names), list(model.units), nq, info)
