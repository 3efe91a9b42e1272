"""Learned joint-space distance approximators (paper §III-C): the fitted functions and their metrics.

One contract (:class:`Approximator`): ``fit(q, d, sample_weight=None)`` → self, ``predict(q)``
(calibrated: raw − offset), ``predict_raw``, ``gradient``, ``to_casadi``, ``n_params``, ``n_flops``,
``save`` / :func:`load_approximator`. Fitting on a dataset, the conservative offset (§V-A), the
lost-range tuning and the recipes are :mod:`hybrid_collision.training`'s.
"""

from hybrid_collision.approximators.base import REGISTRY, Approximator, NotFittedError
from hybrid_collision.approximators.fourier import FourierApproximator
from hybrid_collision.approximators.io import approximator_from_state, load_approximator, make_approximator
from hybrid_collision.approximators.metrics import Metrics, evaluate_metrics
from hybrid_collision.approximators.mlp import MLPApproximator, parse_architecture
from hybrid_collision.approximators.svr import SVRApproximator, fit_svr_n_support

__all__ = [
    "REGISTRY",
    "Approximator",
    "FourierApproximator",
    "MLPApproximator",
    "Metrics",
    "NotFittedError",
    "SVRApproximator",
    "approximator_from_state",
    "evaluate_metrics",
    "fit_svr_n_support",
    "load_approximator",
    "make_approximator",
    "parse_architecture",
]
