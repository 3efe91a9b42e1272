"""The small dense QP of the CBF safety filter, handed to a real QP solver.

Every solver here gets the same problem::

    minimise ½ Σ_i w_i (x_i − t_i)²   subject to   A x ≥ b,   lo ≤ x ≤ hi

(diagonal weights ``w``, target ``t``; ``lo``/``hi`` may hold ±inf). Each adapter calls its package's
own low-level entry (no conversion layer) and reports whether the solver proved the problem solved;
a problem it finds infeasible comes back as ``(None, False)``. The packages are imported on first
use only: ``pip install hybrid-collision[cbf]`` installs the default one.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from hybrid_collision.errors import InputError

#: Solvers the filter can use, with the PyPI package each needs.
SOLVER_PACKAGES = {"daqp": "daqp", "quadprog": "quadprog", "proxsuite": "proxsuite"}
#: Chosen by measured solve time on the filter's problems (benchmarks/cbf.md).
DEFAULT_SOLVER = "daqp"
#: Stands for an infinite bound where a solver wants a number (DAQP's own DAQP_INF).
_INF = 1e30
#: Problem shapes (weights, bounds, rows) whose fixed data an adapter keeps.
_CACHED_PROBLEMS = 64

Solve = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                 tuple["np.ndarray | None", bool]]


def _require(name: str):
    package = SOLVER_PACKAGES[name]
    try:
        return importlib.import_module(package)
    except ImportError:
        raise InputError(f"the CBF filter's QP solver {name!r} needs the package {package!r}: "
                         f"pip install hybrid-collision[cbf] (or pip install {package})") from None


def make_solver(name: str) -> Solve:
    """The adapter ``solve(w, t, A, b, lo, hi) -> (x or None, solved)`` of solver ``name``."""
    if name not in SOLVER_PACKAGES:
        raise InputError(f"unknown QP solver {name!r}; choose one of: {', '.join(SOLVER_PACKAGES)}")
    module = _require(name)
    return {"daqp": _daqp, "quadprog": _quadprog, "proxsuite": _proxsuite}[name](module)


def _daqp(daqp) -> Solve:
    # DAQP: min ½ xᵀHx + fᵀx, blower ≤ [x; A x] ≤ bupper (the first n bounds are simple bounds).
    # A filter solves problems of a few sizes with the same weights and bounds at every step: H, the
    # bound vectors and the constraint types are built once per (weights, bounds, rows) and only the
    # rows' lower bounds are written per solve (inside a control loop each numpy call costs µs).
    problems: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    def solve(w, t, A, b, lo, hi):
        n, k = len(w), len(b)
        key = b"".join((w.tobytes(), lo.tobytes(), hi.tobytes(), k.to_bytes(4, "little")))
        problem = problems.get(key)
        if problem is None:
            if len(problems) >= _CACHED_PROBLEMS:  # weights or bounds that change: do not grow
                problems.clear()
            upper = np.concatenate([np.minimum(hi, _INF), np.full(k, _INF)])
            lower = np.concatenate([np.maximum(lo, -_INF), np.zeros(k)])
            problem = problems[key] = (np.diag(w), upper, lower, np.zeros(n + k, dtype=np.int32))
        H, upper, lower, sense = problem
        lower[n:] = b
        x, _, flag, _ = daqp.solve(H, -w * t, np.ascontiguousarray(A), upper, lower, sense)
        return (np.asarray(x), True) if flag in (1, 2) else (None, False)

    return solve


def _quadprog(quadprog) -> Solve:
    # quadprog (Goldfarb–Idnani): min ½ xᵀGx − aᵀx, Cᵀx ≥ b; the bounds become rows of C
    def solve(w, t, A, b, lo, hi):
        n = len(w)
        eye = np.eye(n)
        low, high = np.isfinite(lo), np.isfinite(hi)
        C = np.vstack([A, eye[low], -eye[high]]).T
        rhs = np.concatenate([b, lo[low], -hi[high]])
        try:
            x = quadprog.solve_qp(np.diag(w), w * t, np.ascontiguousarray(C), rhs, 0)[0]
        except ValueError:  # "constraints are inconsistent, no solution"
            return None, False
        return np.asarray(x), True

    return solve


def _proxsuite(proxsuite) -> Solve:
    proxqp = proxsuite.proxqp
    solved = {proxqp.PROXQP_SOLVED}
    cache: dict[tuple[int, int], object] = {}

    def solve(w, t, A, b, lo, hi):
        n, k = len(w), len(b)
        qp = cache.get((n, k))
        if qp is None:
            qp = cache[n, k] = proxqp.dense.QP(n, 0, k, True)
            qp.settings.eps_abs = 1e-9
            qp.settings.verbose = False
        qp.init(np.diag(w), -w * t, None, None, np.ascontiguousarray(A), b, np.full(k, _INF),
                np.maximum(lo, -_INF), np.minimum(hi, _INF))
        qp.solve()
        if qp.results.info.status not in solved:
            return None, False
        return np.array(qp.results.x), True

    return solve
