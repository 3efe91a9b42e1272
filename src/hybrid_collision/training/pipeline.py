"""Dataset → fitted, calibrated approximator + metrics: what ``hybrid-collision train`` does.

Works on any object with the joint-space dataset fields (docs/architecture.md, *Files*; e.g.
``hybrid_collision.jointspace.dataset.JointSpaceDataset``): ``q``, ``d``, ``in_collision``,
``surface``, ``surface_inside``, ``meta`` (``n_random``, ``tolerance``, ``box``, ``periodic``) and,
for metrics and the Fourier method, a ``grid`` with ``axes``, ``in_collision``, ``d``.

Calibration settings (:class:`~hybrid_collision.training.calibration.CalibrationSettings`)
come as ``calibration={...}`` or inside the options as ``options["calibration"]`` (the
``approximator`` table of a config pair); both are parsed by ``CalibrationSettings.from_dict``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from hybrid_collision.approximators.base import REGISTRY, Approximator
from hybrid_collision.training.calibration import Calibration, CalibrationSettings, calibrate_offset
from hybrid_collision.approximators.io import _ensure_registered, make_approximator
from hybrid_collision.approximators.metrics import Metrics, evaluate_metrics
from hybrid_collision.errors import ConfigError
from hybrid_collision.jointspace.grid import grid_points
from hybrid_collision.logs import ProgressArg, report
from hybrid_collision.validation import bool_list


@dataclass
class TrainResult:
    approximator: Approximator
    calibration: Calibration
    metrics: Metrics | None  # None without a grid in the dataset
    settings: CalibrationSettings | None = None  # the calibration settings used

    def summary(self) -> dict:
        """The ``train --json`` keys and more."""
        out = {
            "method": self.approximator.method,
            "architecture": self.approximator.architecture,
            "n_params": self.approximator.n_params,
            "offset": self.approximator.offset,
            "calibration": self.calibration.to_dict(),
        }
        if self.settings is not None:
            out["calibration_settings"] = self.settings.to_dict()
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
    return [list(map(float, b)) for b in box], list(bool_list(periodic, "the dataset's periodic"))


def split_calibration(options: dict | None, calibration=None) -> tuple[dict, CalibrationSettings]:
    """(approximator options without ``calibration``, the validated settings): the settings of
    ``options["calibration"]`` overridden key by key by those of ``calibration``."""
    options = dict(options or {})
    settings = CalibrationSettings.from_dict(options.pop("calibration", None), "approximator options: calibration")
    if isinstance(calibration, CalibrationSettings):
        return options, calibration
    if calibration is not None:
        CalibrationSettings.from_dict(calibration)  # unknown keys and bad values named as given
        settings = replace(settings, **calibration)
    return options, settings


def calibrate_on_dataset(approx: Approximator, dataset, *, oracle=None, seed: int = 0, calibration=None,
                         signs=None) -> tuple[Calibration, CalibrationSettings]:
    """Conservative offset of ``approx`` from the dataset's colliding points (colliding random
    samples, the colliding end of every surface bisection, the surface samples) and, with
    ``oracle`` and ``search`` on, the surface search (:func:`calibrate_offset`). ``signs``: the
    approximator sees ``signs · q`` (a mirrored pair)."""
    settings = CalibrationSettings.from_dict(calibration)
    meta = getattr(dataset, "meta", {}) or {}
    q = np.asarray(dataset.q, dtype=np.float64)
    d = np.asarray(dataset.d, dtype=np.float64)
    n_random = int(meta.get("n_random", len(q)))
    colliding = np.asarray(dataset.in_collision[:n_random], dtype=bool)
    inside = np.asarray(dataset.surface_inside, dtype=np.float64)
    q_coll = np.vstack([q[:n_random][colliding], inside])
    d_coll = np.concatenate([d[:n_random][colliding], np.zeros(len(inside))])
    surface = np.asarray(dataset.surface, dtype=np.float64)
    if signs is not None:
        signs = np.asarray(signs, dtype=np.float64)
        q_coll, surface = q_coll * signs, surface * signs
    calibration_result = calibrate_offset(
        approx,
        q_coll,
        d_collide=d_coll,
        surface=surface,
        surface_tolerance=float(meta.get("tolerance", 0.0)),
        oracle=oracle if settings.search else None,
        seed=seed,
        **settings.offset_kwargs(),
    )
    return calibration_result, settings


def grid_metrics(approx: Approximator, grid, signs=None, timing: bool = False) -> Metrics:
    """The benchmark metrics of the calibrated ``approx`` on a dataset's held-out grid (docs/architecture.md,
    *Benchmark definitions*)."""
    gq = grid_points(grid.axes)
    if signs is not None:
        gq = gq * np.asarray(signs, dtype=np.float64)
    gd = np.asarray(grid.d, dtype=np.float64).ravel()
    gc = np.asarray(grid.in_collision, dtype=bool).ravel()
    return evaluate_metrics(approx, gq, gd, gc, gq, gc, timing=timing)


def fit_dataset(
    dataset,
    method: str = "mlp",
    options: dict | None = None,
    *,
    oracle=None,
    seed: int = 0,
    progress: ProgressArg = False,
    timing: bool = True,
    calibration=None,
) -> TrainResult:
    """Fit ``method`` with ``options`` on ``dataset``, calibrate (search with ``oracle`` if given —
    the exact collision check ``q (N, k) → bool (N,)`` — else the tangent bound), and measure the
    metrics on the dataset's grid.

    calibration: :class:`CalibrationSettings` or a dict of them (``margin``, ``safety``,
    ``search``, ``search_seeds``, …), merged over ``options["calibration"]``; an unknown key is a
    :class:`ConfigError` that lists the valid ones. ``progress``: as in :mod:`hybrid_collision.logs`
    (the MLP's bar takes True, False or None; a callable gets the step messages only).
    """
    _ensure_registered()
    if method not in REGISTRY:
        raise ConfigError(f"unknown approximator method {method!r}; choose one of {sorted(REGISTRY)}")
    options, settings = split_calibration(options, calibration)
    box, periodic = _box_periodic(dataset)
    options.setdefault("box", box)
    options.setdefault("periodic", periodic)
    params = REGISTRY[method]._param_names()
    if "seed" in params:
        options.setdefault("seed", seed)
    if "progress" in params:
        options.setdefault("progress", progress if progress in (None, True, False) else None)
    approx = make_approximator(method, **options)
    start = time.perf_counter()
    approx.fit_dataset(dataset)
    grid = getattr(dataset, "grid", None)
    searched = oracle is not None and settings.search
    report(progress, f"{method} fitted in {time.perf_counter() - start:.1f} s; calibrating its offset"
                     + (" (a search of the collision surface with the exact oracle)" if searched else ""))
    start = time.perf_counter()
    cal, settings = calibrate_on_dataset(approx, dataset, oracle=oracle, seed=seed, calibration=settings)
    report(progress, f"calibrated in {time.perf_counter() - start:.1f} s: offset {cal.offset:.4f}"
                     + (f", {cal.oracle_calls} exact checks" if searched else ""))
    metrics = grid_metrics(approx, grid, timing=timing) if grid is not None else None
    return TrainResult(approx, cal, metrics, settings)
