"""Learned joint-space distance approximators (paper §III-C), calibration (§V-A) and metrics.

One contract (:class:`Approximator`): ``fit(q, d, sample_weight=None)`` → self, ``predict(q)``
(calibrated: raw − offset), ``predict_raw``, ``gradient``, ``to_casadi``, ``n_params``, ``n_flops``,
``save`` / :func:`load_approximator`.
"""

from hybrid_collision.approximators.base import REGISTRY, Approximator, NotFittedError
from hybrid_collision.approximators.calibration import (
    Calibration,
    CalibrationSettings,
    calibrate_offset,
    count_false_negatives,
    local_spacing,
    search_surface_max,
)
from hybrid_collision.approximators.fourier import FourierApproximator
from hybrid_collision.approximators.io import approximator_from_state, load_approximator, make_approximator
from hybrid_collision.approximators.metrics import Metrics, evaluate_metrics
from hybrid_collision.approximators.mlp import MLPApproximator, parse_architecture
from hybrid_collision.approximators.svr import SVRApproximator, fit_svr_n_support
from hybrid_collision.approximators.pipeline import TrainResult, fit_dataset
from hybrid_collision.approximators.training import surface_weights

__all__ = [
    "REGISTRY",
    "Approximator",
    "Calibration",
    "CalibrationSettings",
    "FourierApproximator",
    "MLPApproximator",
    "Metrics",
    "NotFittedError",
    "SVRApproximator",
    "TrainResult",
    "approximator_from_state",
    "calibrate_offset",
    "count_false_negatives",
    "evaluate_metrics",
    "fit_dataset",
    "fit_svr_n_support",
    "load_approximator",
    "local_spacing",
    "make_approximator",
    "parse_architecture",
    "search_surface_max",
    "surface_weights",
]

