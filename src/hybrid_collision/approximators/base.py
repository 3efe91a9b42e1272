"""The contract every joint-space distance approximator implements (paper §III-C).

scikit-learn style: hyper-parameters in ``__init__``, ``fit(q, d, sample_weight=None)`` returns
``self``, then ``predict`` / ``gradient`` on batched ``(..., k)`` configurations.

**Offset convention.** An approximator carries a conservative shift ``offset`` (paper §V-A,
d̃S = dS − d_off; set by :func:`~hybrid_collision.training.calibration.calibrate_offset`).
``predict`` returns the *calibrated* value ``raw(q) − offset`` — the number the collision model and
the controller use — and ``to_casadi`` returns the same expression; ``predict_raw`` returns the
fitted function without the shift. ``offset`` is 0 until calibrated. The gradient does not depend on
the offset.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import casadi
import numpy as np

from hybrid_collision.approximators.features import FeatureMap, check_box_periodic
from hybrid_collision.errors import HybridCollisionError, InputError
from hybrid_collision.validation import as_finite_array

#: Flop-equivalent charged per transcendental call (tanh, exp, sin, cos) in ``n_flops``; roughly
#: what a libm call costs relative to one multiply-add on a desktop CPU.
TRANSCENDENTAL_FLOPS = 20

#: method name → class, filled by ``Approximator.__init_subclass__``.
REGISTRY: dict[str, type["Approximator"]] = {}


class NotFittedError(HybridCollisionError):
    """The approximator was used before ``fit`` (or ``load``)."""


class Approximator(ABC):
    """Base class: a fitted scalar function d(q) of k joints, with its gradient and CasADi form."""

    #: short method name stored in files ("mlp", "svr", "fourier")
    method: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.method:
            REGISTRY[cls.method] = cls

    def __init__(self, *, periodic=None, box=None):
        if periodic is not None or box is not None:
            check_box_periodic(periodic, box)  # fail early on a bad box or periodic
        self.periodic = None if periodic is None else tuple(bool(p) for p in periodic)
        self.box = None if box is None else np.array(box, dtype=np.float64).tolist()
        self.offset = 0.0
        self.features_: FeatureMap | None = None

    # -- parameters -----------------------------------------------------------------------
    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [n for n, p in sig.parameters.items() if n != "self" and p.kind != p.VAR_KEYWORD]

    def get_params(self) -> dict[str, Any]:
        """The ``__init__`` arguments (JSON-friendly), as in scikit-learn."""
        out = {}
        for name in self._param_names():
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, tuple):
                value = list(value)
            out[name] = value
        return out

    def clone(self) -> "Approximator":
        """A new, unfitted approximator with the same hyper-parameters."""
        return type(self)(**self.get_params())

    #: True when :meth:`fit_dataset` needs the dataset's regular grid (the Fourier method).
    needs_grid = False

    def fit_dataset(self, dataset) -> "Approximator":
        """Fit on a joint-space dataset (its ``q`` and ``d``; a method may use more of it: the
        Fourier method its grid, the MLP its surface samples). The one fit every pipeline calls."""
        return self.fit(np.asarray(dataset.q, dtype=np.float64), np.asarray(dataset.d, dtype=np.float64))

    def fit_summary(self) -> dict:
        """What the fit chose, beyond its parameters (the SVR: its support vectors), for reports."""
        return {}

    # -- fitted state ---------------------------------------------------------------------
    @property
    def is_fitted(self) -> bool:
        return self.features_ is not None

    def _require_fitted(self) -> FeatureMap:
        if self.features_ is None:
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet: call fit(q, d) first "
                "(or load a saved one with load_approximator(path))"
            )
        return self.features_

    @property
    def n_dims(self) -> int:
        """Number of input joints k."""
        return self._require_fitted().n_dims

    @property
    def architecture(self) -> str:
        """Human-readable structure, e.g. ``[4,8,1]`` for an MLP."""
        return self.method

    @property
    @abstractmethod
    def n_params(self) -> int:
        """Number of real parameters the evaluation uses."""

    @abstractmethod
    def cost(self) -> tuple[int, int]:
        """(arithmetic ops, transcendental calls) of one ``predict`` + ``gradient`` evaluation."""

    @property
    def n_flops(self) -> int:
        """Cost estimate of one predict + gradient: arithmetic ops + 20 per transcendental call."""
        ops, trans = self.cost()
        return int(ops + TRANSCENDENTAL_FLOPS * trans)

    # -- validation helpers ---------------------------------------------------------------
    def _setup_features(self, n_dims: int) -> FeatureMap:
        per, box = check_box_periodic(self.periodic, self.box, n_dims)
        self.features_ = FeatureMap(per, box)
        return self.features_

    @staticmethod
    def _check_fit_data(q, d, sample_weight) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        q = as_finite_array(q, "q")
        if q.ndim != 2 or q.shape[0] < 2:
            raise InputError(f"q must be a (N, k) array of N ≥ 2 configurations, got shape {q.shape}")
        d = as_finite_array(d, "d")
        if d.shape != (q.shape[0],):
            raise InputError(f"d must have shape ({q.shape[0]},) (one distance per row of q), got {d.shape}")
        if sample_weight is not None:
            sample_weight = as_finite_array(sample_weight, "sample_weight")
            if sample_weight.shape != d.shape:
                raise InputError(f"sample_weight must have shape {d.shape}, got {sample_weight.shape}")
            if np.any(sample_weight < 0) or not np.any(sample_weight > 0):
                raise InputError("sample_weight must be ≥ 0 with at least one positive weight")
        return q, d, sample_weight

    def _check_q(self, q) -> tuple[np.ndarray, tuple[int, ...]]:
        fm = self._require_fitted()
        arr = as_finite_array(q, "q", fm.n_dims)
        return arr.reshape(-1, fm.n_dims), arr.shape[:-1]

    # -- evaluation -----------------------------------------------------------------------
    @abstractmethod
    def _raw(self, q: np.ndarray) -> np.ndarray:
        """Fitted function on validated (N, k) configurations → (N,)."""

    @abstractmethod
    def _grad(self, q: np.ndarray) -> np.ndarray:
        """Exact gradient of ``_raw`` on (N, k) → (N, k)."""

    @abstractmethod
    def _casadi_raw(self, q_col):
        """CasADi expression of ``_raw`` for a (k × 1) column."""

    @abstractmethod
    def _casadi_grad(self, q_col):
        """CasADi expression (k × 1) of ``_grad`` for a (k × 1) column."""

    def predict_raw(self, q) -> np.ndarray:
        """The fitted function without the conservative offset, (..., k) → (...)."""
        flat, batch = self._check_q(q)
        return self._raw(flat).reshape(batch)

    def predict(self, q) -> np.ndarray:
        """Calibrated distance ``raw(q) − offset`` (radians for joint-space pairs), (..., k) → (...)."""
        flat, batch = self._check_q(q)
        return (self._raw(flat) - self.offset).reshape(batch)

    def gradient(self, q) -> np.ndarray:
        """Analytic ∂d/∂q, exact for the fitted function, (..., k) → (..., k)."""
        flat, batch = self._check_q(q)
        return self._grad(flat).reshape(batch + (flat.shape[1],))

    def _raw_and_grad(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(_raw(q), _grad(q))``; approximators that share work between the two override it."""
        return self._raw(q), self._grad(q)

    def predict_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``(predict(q), gradient(q))`` in one call (one input check, shared work), (..., k) → (...), (..., k)."""
        flat, batch = self._check_q(q)
        raw, grad = self._raw_and_grad(flat)
        return (raw - self.offset).reshape(batch), grad.reshape(batch + (flat.shape[1],))

    def _casadi_column(self, q_sym):
        k = self._require_fitted().n_dims
        if not isinstance(q_sym, (casadi.SX, casadi.MX, casadi.DM)):
            raise InputError(f"q_sym must be a CasADi SX/MX/DM, got {type(q_sym).__name__}")
        if q_sym.numel() != k or min(q_sym.shape) != 1:
            raise InputError(f"q_sym must be a vector of {k} entries, got shape {q_sym.shape}")
        return q_sym if q_sym.shape[1] == 1 else q_sym.T

    def to_casadi(self, q_sym):
        """Scalar CasADi expression equal to ``predict`` (calibrated, offset included)."""
        expr = self._casadi_raw(self._casadi_column(q_sym))
        return expr - self.offset if self.offset != 0.0 else expr

    def gradient_to_casadi(self, q_sym):
        """CasADi column (k × 1) equal to ``gradient`` (analytic, not AD)."""
        return self._casadi_grad(self._casadi_column(q_sym))

    def casadi_function(self, name: str = "approximator", sx: bool = True) -> casadi.Function:
        """``casadi.Function`` q (k) ↦ (d, ∂d/∂q) built from ``to_casadi``/``gradient_to_casadi``."""
        k = self._require_fitted().n_dims
        q = (casadi.SX if sx else casadi.MX).sym("q", k)
        return casadi.Function(name, [q], [self.to_casadi(q), self.gradient_to_casadi(q)], ["q"], ["d", "grad"])

    # -- persistence ----------------------------------------------------------------------
    @abstractmethod
    def _get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Fitted state beyond the hyper-parameters: (JSON scalars, float arrays)."""

    @abstractmethod
    def _set_state(self, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Inverse of ``_get_state`` (raise ``ModelFileError`` on inconsistent content)."""

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Everything needed to rebuild this approximator: (JSON-able meta, arrays).

        Used by :meth:`save` and by containers (a whole collision model) that embed approximators.
        """
        fm = self._require_fitted()
        state, arrays = self._get_state()
        meta = {
            "method": self.method,
            "params": self.get_params(),
            "periodic": list(fm.periodic),
            "box": fm.box.tolist(),
            "offset": float(self.offset),
            "state": state,
        }
        return meta, arrays

    def save(self, path) -> None:
        """Write to ``path`` (``.npz``, no pickle, JSON meta with a format version and checksum)."""
        from hybrid_collision.approximators.io import save_approximator

        save_approximator(self, path)

    @classmethod
    def load(cls, path) -> "Approximator":
        """Read a file written by :meth:`save`; called on a subclass, the method must match."""
        from hybrid_collision.approximators.io import load_approximator

        return load_approximator(path, expected=cls if cls.method else None)

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        fitted = f", fitted {self.architecture}, offset={self.offset:.4g}" if self.is_fitted else ""
        return f"{type(self).__name__}({params}){fitted}"


def clip_pair(clip) -> list:
    """Validate a target saturation ``(low, high)``: low < 0 < high, either may be None."""
    try:
        lo, hi = (None if c is None else float(c) for c in clip)
    except (TypeError, ValueError):
        raise InputError(f"clip must be a pair (low, high), either may be None; got {clip!r}") from None
    if (lo is not None and not lo < 0) or (hi is not None and not hi > 0):
        raise InputError(f"clip must have low < 0 < high (the surface d = 0 inside), got {clip!r}")
    return [lo, hi]


def clip_target(d: np.ndarray, clip) -> np.ndarray:
    """``clip(d, low, high)`` (no-op for ``clip=None``)."""
    if clip is None:
        return d
    lo, hi = clip
    return np.clip(d, -np.inf if lo is None else lo, np.inf if hi is None else hi)
