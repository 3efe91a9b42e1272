"""Training helpers that put the approximator's accuracy where the lost range is decided.

The lost range after calibration is about ``offset × surface length / free area``, and the offset is
the largest error on the colliding side near the surface — so what matters is the error *near the
surface*, not the RMSE over the box.
"""

from __future__ import annotations

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array


def surface_weights(d, scale: float = 0.05, power: float = 1.0) -> np.ndarray:
    """Sample weights ``1 / (scale + |d|)^power``, normalised to mean 1: emphasis on the surface."""
    d = as_finite_array(d, "d")
    if not (scale > 0 and power >= 0):
        raise InputError(f"need scale > 0 and power ≥ 0, got scale={scale!r}, power={power!r}")
    w = 1.0 / (scale + np.abs(d)) ** power
    return w / w.mean()
