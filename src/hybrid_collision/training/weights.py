"""Training helpers that put the approximator's accuracy where the lost range is decided.

The lost range after calibration is about ``offset × surface length / free area``, and the offset is
the largest error on the colliding side near the surface — so what matters is the error *near the
surface*, not the RMSE over the box.
"""

from __future__ import annotations

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.validation import as_finite_array, positive_int


def surface_weights(d, scale: float = 0.05, power: float = 1.0) -> np.ndarray:
    """Sample weights ``1 / (scale + |d|)^power``, normalised to mean 1: emphasis on the surface."""
    d = as_finite_array(d, "d")
    if not (scale > 0 and power >= 0):
        raise InputError(f"need scale > 0 and power ≥ 0, got scale={scale!r}, power={power!r}")
    w = 1.0 / (scale + np.abs(d)) ** power
    return w / w.mean()


def subsample_saturated(
    target: np.ndarray, clip, sample_weight: np.ndarray | None, max_samples: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Rows to train on when there are more than ``max_samples``, and their weights.

    Only samples whose target the clip saturates (a constant far from the surface) are dropped, a
    seeded uniform share of them; the kept ones carry the dropped weight, so the loss keeps its
    expectation. Near-surface samples — where the lost range is decided — are all kept, and at
    least a tenth of the saturated ones.
    """
    n = len(target)
    w = np.ones(n) if sample_weight is None else np.asarray(sample_weight, dtype=np.float64)
    max_samples = positive_int(max_samples, "max_samples")
    if n <= max_samples or clip is None:
        return np.arange(n), w
    low, high = clip
    saturated = np.zeros(n, dtype=bool)
    if low is not None:
        saturated |= target <= low
    if high is not None:
        saturated |= target >= high
    sat = np.flatnonzero(saturated)
    n_keep = max(max_samples - (n - len(sat)), len(sat) // 10)  # never fewer than a tenth
    keep_sat = np.sort(np.random.default_rng(seed).choice(sat, size=min(n_keep, len(sat)), replace=False))
    rows = np.sort(np.concatenate([np.flatnonzero(~saturated), keep_sat]))
    w_out = w[rows].copy()
    if len(keep_sat):  # the saturated rows kept are exactly keep_sat
        w_out[saturated[rows]] *= w[sat].sum() / w[keep_sat].sum()
    return rows, w_out
