"""Training an approximator on a joint-space dataset: the fit on a dataset view, sample weights, the
lost-range tuning and tangent penalty, the named recipes, and the conservative offset (paper §V-A).

:func:`fit_dataset` is the entry point (fit, calibrate, grid metrics → :class:`TrainResult`);
:func:`calibrate_offset` the offset alone. See ``docs/architecture.md``.
"""

from hybrid_collision.training.calibration import (
    Calibration,
    CalibrationSettings,
    calibrate_offset,
    count_false_negatives,
    local_spacing,
    search_surface_max,
)
from hybrid_collision.training.pipeline import TrainResult, fit_dataset
from hybrid_collision.training.weights import surface_weights

__all__ = [
    "Calibration",
    "CalibrationSettings",
    "TrainResult",
    "calibrate_offset",
    "count_false_negatives",
    "fit_dataset",
    "local_spacing",
    "search_surface_max",
    "surface_weights",
]
