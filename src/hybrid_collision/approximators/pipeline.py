"""Dataset → fitted, calibrated approximator + metrics: what ``hybrid-collision train`` does.

Works on any object with the joint-space dataset fields (DESIGN §6; e.g.
``hybrid_collision.jointspace.dataset.JointSpaceDataset``): ``q``, ``d``, ``in_collision``,
``surface``, ``surface_inside``, ``meta`` (``n_random``, ``tolerance``, ``box``, ``periodic``) and,
for metrics and the Fourier method, a ``grid`` with ``axes``, ``in_collision``, ``d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid_collision.approximators.base import REGISTRY, Approximator
from hybrid_collision.approximators.calibration import Calibration, calibrate_offset
from hybrid_collision.approximators.io import _ensure_registered, make_approximator
from hybrid_collision.approximators.metrics import Metrics, evaluate_metrics
from hybrid_collision.errors import ConfigError, InputError


@dataclass
class TrainResult:
    approximator: Approximator
    calibration: Calibration
    metrics: Metrics | None  # None without a grid in the dataset

    def summary(self) -> dict:
        """The ``train --json`` keys (DESIGN §6) and more."""
        out = {
            "method": self.approximator.method,
            "architecture": self.approximator.architecture,
            "n_params": self.approximator.n_params,
            "offset": self.approximator.offset,
            "calibration": self.calibration.to_dict(),
        }
        if self.metrics is not None:
            m = self.metrics.to_dict()
            out.update({k: m[k] for k in ("rmse", "false_negatives", "lost_range_pct")})
            out["metrics"] = m
        return out


def _box_periodic(dataset) -> tuple[list, list]:
    meta = getattr(dataset, "meta", {}) or {}
    box, periodic = meta.get("box"), meta.get("periodic")
    if box is None or periodic is None:
        k = np.asarray(dataset.q).shape[1]
        return [[-np.pi, np.pi]] * k, [True] * k
    return [list(map(float, b)) for b in box], [bool(p) for p in periodic]


def fit_dataset(
    dataset,
    method: str = "mlp",
    options: dict | None = None,
    *,
    oracle=None,
    seed: int = 0,
    progress: bool = False,
    timing: bool = True,
) -> TrainResult:
    """Fit ``method`` with ``options`` on ``dataset``, calibrate (search with ``oracle`` if given —
    the exact collision check ``q (N, k) → bool (N,)`` — else the tangent bound), and measure the
    metrics on the dataset's grid."""
    _ensure_registered()
    if method not in REGISTRY:
        raise ConfigError(f"unknown approximator method {method!r}; choose one of {sorted(REGISTRY)}")
    options = dict(options or {})
    box, periodic = _box_periodic(dataset)
    options.setdefault("box", box)
    options.setdefault("periodic", periodic)
    if method in ("mlp", "svr"):
        options.setdefault("seed", seed)
    if method == "mlp":
        options.setdefault("progress", progress)
    approx = make_approximator(method, **options)
    q = np.asarray(dataset.q, dtype=np.float64)
    d = np.asarray(dataset.d, dtype=np.float64)
    grid = getattr(dataset, "grid", None)
    if method == "fourier":
        if grid is None:
            raise InputError("the Fourier approximator needs the dataset's grid: sample it with a grid")
        origin = [float(a[0]) for a in grid.axes]
        approx.fit_grid(np.asarray(grid.d, dtype=np.float64), origin=origin)
    else:
        approx.fit(q, d)

    meta = getattr(dataset, "meta", {}) or {}
    n_random = int(meta.get("n_random", len(q)))
    colliding = np.asarray(dataset.in_collision[:n_random], dtype=bool)
    q_coll = np.vstack([q[:n_random][colliding], np.asarray(dataset.surface_inside, dtype=np.float64)])
    d_coll = np.concatenate([d[:n_random][colliding], np.zeros(len(dataset.surface_inside))])
    calibration = calibrate_offset(
        approx,
        q_coll,
        d_collide=d_coll,
        surface=np.asarray(dataset.surface, dtype=np.float64),
        surface_tolerance=float(meta.get("tolerance", 0.0)),
        oracle=oracle,
        seed=seed,
    )
    metrics = None
    if grid is not None:
        gq = np.stack([m.ravel() for m in np.meshgrid(*grid.axes, indexing="ij")], axis=-1)
        gd = np.asarray(grid.d, dtype=np.float64).ravel()
        gc = np.asarray(grid.in_collision, dtype=bool).ravel()
        metrics = evaluate_metrics(approx, gq, gd, gc, gq, gc, timing=timing)
    return TrainResult(approx, calibration, metrics)
