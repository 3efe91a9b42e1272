"""Learned joint-space distance approximators (paper §III-C), calibration (§V-A) and metrics.

One contract (:class:`Approximator`): ``fit(q, d, sample_weight=None)`` → self, ``predict(q)``
(calibrated: raw − offset), ``predict_raw``, ``gradient``, ``to_casadi``, ``n_params``, ``n_flops``,
``save`` / :func:`load_approximator`.
"""

from hybrid_collision.approximators.base import REGISTRY, Approximator, NotFittedError
from hybrid_collision.approximators.calibration import (
    Calibration,
    calibrate_offset,
    count_false_negatives,
    local_spacing,
)
from hybrid_collision.approximators.fourier import FourierApproximator
from hybrid_collision.approximators.io import approximator_from_state, load_approximator
from hybrid_collision.approximators.metrics import Metrics, evaluate_metrics
from hybrid_collision.approximators.mlp import MLPApproximator, parse_architecture
from hybrid_collision.approximators.svr import SVRApproximator, fit_svr_n_support
from hybrid_collision.approximators.training import surface_weights

__all__ = [
    "REGISTRY",
    "Approximator",
    "Calibration",
    "FourierApproximator",
    "MLPApproximator",
    "Metrics",
    "NotFittedError",
    "SVRApproximator",
    "approximator_from_state",
    "calibrate_offset",
    "count_false_negatives",
    "evaluate_metrics",
    "fit_svr_n_support",
    "load_approximator",
    "local_spacing",
    "parse_architecture",
    "surface_weights",
]


def make_approximator(method: str, **options) -> Approximator:
    """Build an unfitted approximator by method name (``mlp``, ``svr``, ``fourier``) and options."""
    from hybrid_collision.errors import ConfigError

    if method not in REGISTRY:
        raise ConfigError(f"unknown approximator method {method!r}; choose one of {sorted(REGISTRY)}")
    try:
        return REGISTRY[method](**options)
    except TypeError as exc:
        raise ConfigError(f"bad option for the {method} approximator: {exc}") from None


__all__.append("make_approximator")
