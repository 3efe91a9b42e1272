"""Support-vector regression approximator with a Gaussian (RBF) kernel (paper §III-C-4).

``d(q) = Σ_i α_i exp(−γ ‖x(q) − s_i‖²) + b`` on the same cos/sin input map as the MLP; the
support vectors ``s_i``, dual coefficients ``α_i`` and intercept ``b`` are copied out of
scikit-learn's ``SVR``. The number of support vectors is set by ``epsilon`` (points inside the
ε-tube are not support vectors), ``C`` and the training subsample size ``n_train``;
:func:`fit_svr_n_support` searches ``epsilon`` for a target count (the paper's 313 and 47 rows).
"""

from __future__ import annotations

import math
import sys
from typing import Any

import casadi
import numpy as np
from sklearn.svm import SVR
from threadpoolctl import threadpool_limits

from hybrid_collision.approximators.base import Approximator, clip_pair, clip_target
from hybrid_collision.errors import InputError, ModelFileError

#: rows per block when evaluating the kernel (bounds memory to ~block × n_SV × m doubles)
_BLOCK = 4096


class SVRApproximator(Approximator):
    """RBF-kernel SVR on ``[cos q, sin q]`` features.

    Parameters
    ----------
    C, epsilon: SVR regularisation and ε-tube half-width (radians).
    gamma: kernel width on the features, or ``"scale"`` (scikit-learn's 1 / (m · Var x)).
    n_train: fit on a seeded random subsample of this size (None = all samples); SVR training is
        O(N²)–O(N³), and the subsample bounds the number of support vectors.
    clip: ``(low, high)`` saturation of the target, as for the MLP.
    seed: subsample seed.
    """

    method = "svr"

    def __init__(
        self,
        *,
        C: float = 10.0,
        epsilon: float = 0.01,
        gamma: float | str = "scale",
        n_train: int | None = 2000,
        clip=None,
        seed: int = 0,
        tol: float = 1e-4,
        periodic=None,
        box=None,
        progress: bool = False,
    ):
        super().__init__(periodic=periodic, box=box)
        self.C = float(C)
        self.epsilon = float(epsilon)
        self.gamma = gamma if isinstance(gamma, str) else float(gamma)
        self.n_train = None if n_train is None else int(n_train)
        self.clip = None if clip is None else clip_pair(clip)
        self.seed = int(seed)
        self.tol = float(tol)
        self.progress = bool(progress)
        if not (self.C > 0 and self.epsilon >= 0 and self.tol > 0):
            raise InputError(f"need C > 0, epsilon ≥ 0, tol > 0; got C={C!r}, epsilon={epsilon!r}, tol={tol!r}")
        if isinstance(self.gamma, str) and self.gamma not in ("scale", "auto"):
            raise InputError(f"gamma must be a positive number, 'scale' or 'auto', got {gamma!r}")
        if not isinstance(self.gamma, str) and not (self.gamma > 0 and math.isfinite(self.gamma)):
            raise InputError(f"gamma must be a positive number, got {gamma!r}")
        if self.n_train is not None and self.n_train < 2:
            raise InputError(f"n_train must be ≥ 2 or None, got {n_train!r}")
        self.support_vectors_ = np.zeros((0, 0))
        self.dual_coef_ = np.zeros(0)
        self.intercept_ = 0.0
        self.gamma_ = 0.0

    def target(self, d: np.ndarray) -> np.ndarray:
        """The training target: ``d``, saturated by ``clip`` if set."""
        return clip_target(d, self.clip)

    def fit(self, q, d, sample_weight=None) -> "SVRApproximator":
        """Fit on ``q`` (N, k), ``d`` (N,); uses a seeded subsample of ``n_train`` rows."""
        q, d, sample_weight = self._check_fit_data(q, d, sample_weight)
        fm = self._setup_features(q.shape[1])
        idx = np.arange(len(d))
        if self.n_train is not None and self.n_train < len(d):
            idx = np.sort(np.random.default_rng(self.seed).choice(len(d), self.n_train, replace=False))
        x = fm.transform(q[idx])
        reg = SVR(kernel="rbf", C=self.C, epsilon=self.epsilon, gamma=self.gamma, tol=self.tol, cache_size=500)
        if self.progress:
            print(f"SVR: fitting {len(idx)} samples…", file=sys.stderr, flush=True)
        with threadpool_limits(1):
            reg.fit(x, self.target(d[idx]), sample_weight=None if sample_weight is None else sample_weight[idx])
        self.support_vectors_ = np.array(reg.support_vectors_, dtype=np.float64)
        self.dual_coef_ = np.array(reg.dual_coef_[0], dtype=np.float64)
        self.intercept_ = float(reg.intercept_[0])
        self.gamma_ = float(reg._gamma)
        return self

    @property
    def n_support(self) -> int:
        return int(len(self.dual_coef_))

    # -- evaluation -----------------------------------------------------------------------
    def _kernel_blocks(self, x):
        s = self.support_vectors_
        for i in range(0, len(x), _BLOCK):
            diff = x[i : i + _BLOCK, None, :] - s[None, :, :]  # (B, S, m)
            yield i, diff, np.exp(-self.gamma_ * np.sum(diff * diff, axis=-1))  # (B, S)

    def _raw(self, q):
        x = self.features_.transform(q)
        out = np.empty(len(x))
        for i, _, kern in self._kernel_blocks(x):
            out[i : i + len(kern)] = kern @ self.dual_coef_ + self.intercept_
        return out

    def _grad(self, q):
        x = self.features_.transform(q)
        gx = np.empty_like(x)
        for i, diff, kern in self._kernel_blocks(x):
            gx[i : i + len(kern)] = -2.0 * self.gamma_ * np.einsum("bs,bsm->bm", kern * self.dual_coef_, diff)
        return self.features_.chain(q, gx)

    def _casadi_terms(self, q_col):
        x = self.features_.to_casadi(q_col)
        s = self.support_vectors_
        ones = casadi.DM.ones(1, s.shape[0])
        diff = casadi.mtimes(x, ones) - casadi.DM(s.T)  # (m, S)
        sq = casadi.sum1(diff * diff)  # (1, S)
        kern = casadi.exp(-self.gamma_ * sq)
        return diff, kern

    def _casadi_raw(self, q_col):
        _, kern = self._casadi_terms(q_col)
        return casadi.mtimes(kern, casadi.DM(self.dual_coef_)) + self.intercept_

    def _casadi_grad(self, q_col):
        diff, kern = self._casadi_terms(q_col)
        weights = kern * casadi.DM(self.dual_coef_).T  # (1, S)
        gx = -2.0 * self.gamma_ * casadi.mtimes(diff, weights.T)  # (m, 1)
        return self.features_.chain_to_casadi(q_col, gx)

    # -- description ----------------------------------------------------------------------
    @property
    def architecture(self) -> str:
        self._require_fitted()
        return f"{self.n_support} SV"

    @property
    def n_params(self) -> int:
        fm = self._require_fitted()
        return int(self.n_support * (fm.n_features + 1) + 2)

    def cost(self) -> tuple[int, int]:
        fm = self._require_fitted()
        m, s = fm.n_features, self.n_support
        per_sv = 3 * m + 2 + 2 + (2 * m + 1)  # distance, exp arg, value, gradient accumulation
        f_ops, f_trans = fm.cost()
        return s * per_sv + 1 + f_ops, s + f_trans

    # -- persistence ----------------------------------------------------------------------
    def _get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        state = {"intercept": self.intercept_, "gamma_value": self.gamma_}
        return state, {"support_vectors": self.support_vectors_, "dual_coef": self.dual_coef_}

    def _set_state(self, state, arrays) -> None:
        s, a = arrays["support_vectors"], arrays["dual_coef"]
        m = self.features_.n_features
        if s.ndim != 2 or s.shape[1] != m or a.shape != (s.shape[0],) or s.dtype != np.float64 or a.dtype != np.float64:
            raise ModelFileError(f"SVR file has support vectors {s.shape} and coefficients {a.shape}; expected (S, {m}) and (S,)")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(a))):
            raise ModelFileError("SVR file holds non-finite values")
        gamma, intercept = float(state["gamma_value"]), float(state["intercept"])
        if not (gamma > 0 and math.isfinite(gamma) and math.isfinite(intercept)):
            raise ModelFileError(f"SVR file has an invalid gamma {gamma!r} or intercept {intercept!r}")
        self.support_vectors_, self.dual_coef_ = s, a
        self.gamma_, self.intercept_ = gamma, intercept


def fit_svr_n_support(q, d, n_support: int, *, sample_weight=None, rel_tol: float = 0.05, max_steps: int = 20, **params) -> SVRApproximator:
    """Fit SVRs, bisecting ``epsilon`` (log scale) until the support-vector count is within
    ``rel_tol`` of ``n_support`` (or the closest one after ``max_steps``). Deterministic."""
    if n_support < 1:
        raise InputError(f"n_support must be ≥ 1, got {n_support}")
    params.pop("epsilon", None)
    d_arr = np.asarray(d, dtype=np.float64)
    lo, hi = 1e-6, float(np.ptp(d_arr)) if d_arr.size else 1.0
    best = None
    for _ in range(max_steps):
        eps = math.sqrt(lo * hi)
        approx = SVRApproximator(epsilon=eps, **params).fit(q, d, sample_weight)
        gap = abs(approx.n_support - n_support)
        if best is None or gap < best[0]:
            best = (gap, approx)
        if gap <= rel_tol * n_support:
            break
        if approx.n_support > n_support:
            lo = eps  # too many support vectors: widen the tube
        else:
            hi = eps
    return best[1]
