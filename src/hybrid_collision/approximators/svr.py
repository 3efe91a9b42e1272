"""Support-vector regression approximator with a Gaussian (RBF) kernel (paper §III-C-4).

``d(q) = Σ_i α_i exp(−γ ‖x(q) − s_i‖²) + b`` on the same cos/sin input map as the MLP; the
support vectors ``s_i``, dual coefficients ``α_i`` and intercept ``b`` are copied out of
scikit-learn's ``SVR``. The number of support vectors is set by ``epsilon`` (points inside the
ε-tube are not support vectors), ``C`` and the training subsample size ``n_train``; with
``n_support=K`` the approximator searches ``epsilon`` itself for about K support vectors (the
paper's 313 and 47 rows) and reports the count it reached as ``n_support_``.
"""

from __future__ import annotations

import math
from typing import Any

import casadi
import numpy as np
from sklearn.svm import SVR
from threadpoolctl import threadpool_limits

from hybrid_collision.approximators.base import Approximator, clip_pair, clip_target
from hybrid_collision.errors import InputError, ModelFileError
from hybrid_collision.logs import report
from hybrid_collision.validation import int_at_least, positive_int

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
    n_support: target number of support vectors, or None (use ``epsilon`` as given). ``fit`` then
        searches ε on the same subsample (log scale, from ``epsilon``: bracketing by factors of 4,
        then safeguarded interpolation of log(count)) until the count is within ``n_support_rtol``
        of the target, or keeps the closest after ``n_support_max_fits`` fits. Deterministic.
        The ε used is ``epsilon_``, the count reached ``n_support_``.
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
        n_support: int | None = None,
        n_support_rtol: float = 0.05,
        n_support_max_fits: int = 20,
        periodic=None,
        box=None,
        progress: bool | None = False,
    ):
        super().__init__(periodic=periodic, box=box)
        self.C = float(C)
        self.epsilon = float(epsilon)
        self.gamma = gamma if isinstance(gamma, str) else float(gamma)
        self.n_train = None if n_train is None else int_at_least(n_train, "n_train (None = all samples)", 2)
        self.clip = None if clip is None else clip_pair(clip)
        self.seed = int(seed)
        self.tol = float(tol)
        self.progress = None if progress is None else bool(progress)
        if not (self.C > 0 and self.epsilon >= 0 and self.tol > 0):
            raise InputError(f"need C > 0, epsilon ≥ 0, tol > 0; got C={C!r}, epsilon={epsilon!r}, tol={tol!r}")
        if isinstance(self.gamma, str) and self.gamma not in ("scale", "auto"):
            raise InputError(f"gamma must be a positive number, 'scale' or 'auto', got {gamma!r}")
        if not isinstance(self.gamma, str) and not (self.gamma > 0 and math.isfinite(self.gamma)):
            raise InputError(f"gamma must be a positive number, got {gamma!r}")
        self.n_support = None if n_support is None else positive_int(n_support, "n_support")
        self.n_support_rtol = float(n_support_rtol)
        self.n_support_max_fits = positive_int(n_support_max_fits, "n_support_max_fits")
        if not (0 <= self.n_support_rtol < 1 and math.isfinite(self.n_support_rtol)):
            raise InputError(f"n_support_rtol must be in [0, 1), got {n_support_rtol!r}")
        if self.n_support is not None and self.epsilon <= 0:
            raise InputError("with n_support, epsilon is the search's starting point and must be > 0")
        self.support_vectors_ = np.zeros((0, 0))
        self.dual_coef_ = np.zeros(0)
        self.intercept_ = 0.0
        self.gamma_ = 0.0
        self.epsilon_ = self.epsilon

    def target(self, d: np.ndarray) -> np.ndarray:
        """The training target: ``d``, saturated by ``clip`` if set."""
        return clip_target(d, self.clip)

    def fit_summary(self) -> dict:
        return {"n_support": int(self.n_support_), "epsilon": float(self.epsilon_)}

    def fit(self, q, d, sample_weight=None) -> "SVRApproximator":
        """Fit on ``q`` (N, k), ``d`` (N,); uses a seeded subsample of ``n_train`` rows (and, with
        ``n_support``, searches ε on it)."""
        q, d, sample_weight = self._check_fit_data(q, d, sample_weight)
        fm = self._setup_features(q.shape[1])
        idx = np.arange(len(d))
        if self.n_train is not None and self.n_train < len(d):
            idx = np.sort(np.random.default_rng(self.seed).choice(len(d), self.n_train, replace=False))
        x, y = fm.transform(q[idx]), self.target(d[idx])
        w = None if sample_weight is None else sample_weight[idx]
        if self.n_support is not None and self.n_support > len(idx):
            raise InputError(
                f"n_support={self.n_support} exceeds the {len(idx)} training rows (every support vector is one); "
                "raise n_train (or give more samples)"
            )
        with threadpool_limits(1):
            if self.n_support is None:
                reg, eps = self._fit_svr(x, y, w, self.epsilon), self.epsilon
            else:
                reg, eps = self._search_epsilon(x, y, w)
        self.support_vectors_ = np.array(reg.support_vectors_, dtype=np.float64)
        self.dual_coef_ = np.array(reg.dual_coef_[0], dtype=np.float64)
        self.intercept_ = float(reg.intercept_[0])
        self.gamma_ = float(reg._gamma)
        self.epsilon_ = float(eps)
        return self

    def _fit_svr(self, x, y, w, epsilon: float) -> SVR:
        reg = SVR(kernel="rbf", C=self.C, epsilon=epsilon, gamma=self.gamma, tol=self.tol, cache_size=500)
        report(self.progress, f"SVR: fitting {len(x)} samples, epsilon {epsilon:.4g}…")
        return reg.fit(x, y, sample_weight=w)

    def _search_epsilon(self, x, y, w) -> tuple[SVR, float]:
        """ε for ``n_support`` support vectors: the count falls as ε grows (fewer points outside
        the tube). Bracket from ``epsilon`` by factors of 4 within [1e-9, ptp(y)], then shrink the
        bracket in log ε, stepping where log(1 + count) interpolates to the target (bisection when
        that falls in the outer 10 % of the bracket). Returns the closest fit."""
        target = self.n_support
        tol = self.n_support_rtol * target
        lo, hi = 1e-9, max(float(np.ptp(y)), 1e-6)  # ε ≥ ptp(y): the tube holds every point
        lo_n = hi_n = None  # counts at the bracket ends once measured
        eps = min(max(self.epsilon, lo), hi)
        best: tuple[float, SVR, float] | None = None
        for _ in range(self.n_support_max_fits):
            reg = self._fit_svr(x, y, w, eps)
            n = len(reg.dual_coef_[0])
            if best is None or abs(n - target) < best[0]:
                best = (abs(n - target), reg, eps)
            if abs(n - target) <= tol:
                break
            if n > target:
                lo, lo_n = eps, n  # too many support vectors: widen the tube
            else:
                hi, hi_n = eps, n
            a, b = math.log(lo), math.log(hi)
            if lo_n is None:
                eps = max(eps / 4.0, lo)
            elif hi_n is None:
                eps = min(eps * 4.0, hi)
            else:
                ya, yb, yt = math.log1p(lo_n), math.log1p(hi_n), math.log1p(target)
                t = (ya - yt) / (ya - yb) if ya != yb else 0.5
                t = t if 0.1 <= t <= 0.9 else 0.5
                eps = math.exp(a + t * (b - a))
            if lo_n is not None and hi_n is not None and hi / lo < 1.001:
                break  # the bracket has closed: the count jumps over the target here
        return best[1], best[2]

    @property
    def n_support_(self) -> int:
        """Number of support vectors of the fitted model."""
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
        return f"{self.n_support_} SV"

    @property
    def n_params(self) -> int:
        fm = self._require_fitted()
        return int(self.n_support_ * (fm.n_features + 1) + 2)

    def cost(self) -> tuple[int, int]:
        fm = self._require_fitted()
        m, s = fm.n_features, self.n_support_
        per_sv = 3 * m + 2 + 2 + (2 * m + 1)  # distance, exp arg, value, gradient accumulation
        f_ops, f_trans = fm.cost()
        return s * per_sv + 1 + f_ops, s + f_trans

    # -- persistence ----------------------------------------------------------------------
    def _get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        state = {"intercept": self.intercept_, "gamma_value": self.gamma_, "epsilon_value": self.epsilon_}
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
        self.epsilon_ = float(state.get("epsilon_value", self.epsilon))  # files before n_support: as given


def fit_svr_n_support(q, d, n_support: int, *, sample_weight=None, rel_tol: float = 0.05, max_steps: int = 20,
                      **params) -> SVRApproximator:
    """``SVRApproximator(n_support=n_support, …).fit(q, d)`` (kept for existing callers)."""
    return SVRApproximator(n_support=n_support, n_support_rtol=rel_tol, n_support_max_fits=max_steps,
                           **params).fit(q, d, sample_weight)
