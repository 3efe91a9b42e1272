"""One close pair, end to end: config → dataset (paper §III-B) → fitted, conservatively
calibrated approximator (§III-C, §V-A) → metrics; :func:`train_file` is
``hybrid-collision train``."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from hybrid_collision.training.pipeline import (
    TrainResult,
    calibrate_on_dataset,
    fit_dataset,
    grid_metrics,
    split_calibration,
)
from hybrid_collision.config import JointSpacePairConfig
from hybrid_collision.errors import ConfigError, InputError
from hybrid_collision.jointspace import grid as _grid
from hybrid_collision.jointspace.dataset import JointSpaceDataset, sample_dataset
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.pair import JointSpacePair
from hybrid_collision.jointspace.sampling import check_sample_size
from hybrid_collision.model import json_safe
from hybrid_collision.validation import int_at_least

__all__ = ["dataset_oracle", "pair_from_config", "pair_oracle", "recalibrate_mirrored", "resolve_options",
           "sample_pair", "train_file", "train_pair"]


def pair_from_config(robot, cfg: JointSpacePairConfig) -> JointSpacePair:
    """The :class:`JointSpacePair` described by a config entry (its defaults: box and q_rest from
    the joint limits)."""
    return JointSpacePair(
        robot, list(cfg.bodies_a), list(cfg.bodies_b), list(cfg.joints),
        box=None if cfg.box is None else np.array(cfg.box), q_rest=dict(cfg.q_rest), name=cfg.name,
    )


def sample_pair(robot, cfg: JointSpacePairConfig, *, seed: int = 0, jobs: int = 1, grid: bool = True,
                progress: bool | None = None, n_random: int | None = None, n_surface: int | None = None,
                grid_resolution: int | None = None, scheduler: str | None = None) -> JointSpaceDataset:
    """Sample the dataset of a config's joint-space pair (sizes from the config unless given);
    sizes that cannot fit in memory are refused before any sampling. ``jobs``, ``scheduler``:
    where the oracle's chunks run (:func:`~hybrid_collision.jointspace.dataset.sample_dataset`)."""
    n_random = int_at_least(cfg.n_random if n_random is None else n_random, "n_random", 2)
    n_surface = int_at_least(cfg.n_surface if n_surface is None else n_surface, "n_surface", 1)
    check_sample_size(n_random, n_surface, len(cfg.joints))
    resolution = (cfg.grid if grid_resolution is None else grid_resolution) if grid else None
    if resolution is not None:
        _grid.grid_resolution(resolution, len(cfg.joints))
    return sample_dataset(
        pair_from_config(robot, cfg),
        n_random=n_random,
        n_surface=n_surface,
        seed=seed,
        tolerance=cfg.tolerance,
        jobs=jobs,
        grid=resolution,
        progress=progress,
        scheduler=scheduler,
    )


def pair_oracle(robot, cfg: JointSpacePairConfig, signs=None):
    """Exact mesh collision check ``q (N, k) → bool (N,)`` of a config's pair, optionally in
    mirrored coordinates (``signs · q``); used by the calibration search."""
    oracle = CollisionOracle(pair_from_config(robot, cfg))
    if signs is None:
        return oracle.in_collision
    signs = np.asarray(signs, dtype=float)
    return lambda q: oracle.in_collision(np.asarray(q) * signs)


def train_pair(dataset: JointSpaceDataset, method: str = "mlp", options: dict | None = None, *,
               seed: int = 0, oracle=None, progress: bool = False, timing: bool = False,
               calibration=None) -> TrainResult:
    """Fit ``method`` on the dataset, calibrate it conservatively (colliding samples, the
    colliding bracket ends, the surface, and a search with the exact ``oracle`` if given) and
    score it on the dataset's held-out grid. ``calibration``: settings of the offset
    (:class:`~hybrid_collision.training.calibration.CalibrationSettings` keys; they may also
    come as ``options["calibration"]``, the config's ``approximator.calibration`` table). ``options``
    may name a ``recipe`` or an ``architecture`` (:func:`resolve_options`)."""
    seed = int_at_least(seed, "seed", 0)
    return fit_dataset(dataset, method, resolve_options(method, options), oracle=oracle, seed=seed,
                       progress=progress, timing=timing, calibration=calibration)


def recalibrate_mirrored(source_approximator, dataset: JointSpaceDataset, signs, *, oracle=None,
                         seed: int = 0, calibration=None) -> TrainResult:
    """Reuse a trained approximator on a mirrored pair (``d(q) = f(signs · q)``) with that pair's
    own conservative offset, from its own exact colliding points: the meshes of mirrored legs are
    only nearly symmetric (0.13 mm on Solo12), so an offset cannot be carried over.
    ``oracle``: the mirrored pair's exact check in the approximator's coordinates.
    ``calibration``: settings of the offset, as for :func:`train_pair`."""
    from hybrid_collision.approximators import approximator_from_state

    seed = int_at_least(seed, "seed", 0)
    meta, arrays = source_approximator.to_state()
    approx = approximator_from_state(meta, arrays, "mirrored approximator")
    cal, settings = calibrate_on_dataset(approx, dataset, oracle=oracle, seed=seed, calibration=calibration,
                                         signs=signs)
    metrics = grid_metrics(approx, dataset.grid, signs=signs) if dataset.grid is not None else None
    return TrainResult(approx, cal, metrics, settings)


def resolve_options(method: str, options: dict | None) -> dict:
    """``train_pair`` options from user-level ones: a ``recipe`` → its options (those given win,
    :mod:`~hybrid_collision.training.recipes`), ``architecture`` (``"[4,8,1]"``) → ``hidden``
    for the MLP; everything else passes through (the SVR's ``n_support`` is its own option)."""
    from hybrid_collision.training.recipes import apply_recipe

    opts = apply_recipe(method, options)
    if method == "mlp" and "architecture" in opts:
        from hybrid_collision.approximators import parse_architecture

        if "hidden" in opts:
            raise ConfigError("give the MLP's hidden widths or its architecture, not both")
        _, hidden = parse_architecture(str(opts.pop("architecture")))
        opts["hidden"] = list(hidden)
    return opts


def dataset_oracle(dataset):
    """Exact collision check ``q (N, k) → bool (N,)`` rebuilt from a dataset's ``meta`` (robot
    source, bodies, joints, box, rest pose), for the calibration search."""
    from hybrid_collision.robot import load_robot_from_source

    meta = dataset.meta
    try:
        source = meta["source"]
        robot = load_robot_from_source(source)
        pair = JointSpacePair(robot, list(meta["bodies_a"]), list(meta["bodies_b"]), list(meta["joints"]),
                              box=np.array(meta["box"]), q_rest=np.array(meta["q_rest"]), name=meta["pair"])
    except KeyError as exc:
        raise InputError(
            f"the dataset's meta lacks {exc} to rebuild its collision checker; train with search=False "
            "(`--no-search`) or re-sample the dataset"
        ) from None
    return CollisionOracle(pair).in_collision


def train_file(
    dataset_path,
    method: str = "mlp",
    options: dict | None = None,
    seed: int = 0,
    out_path=None,
    *,
    search: bool = True,
    calibration: dict | None = None,
    timing: bool = True,
    progress: bool = False,
) -> dict:
    """``hybrid-collision train``: load a dataset, run :func:`~hybrid_collision.learning.train_pair`,
    save the calibrated approximator to ``out_path`` and return the ``train --json`` keys
    (``method, architecture, n_params, rmse, offset, false_negatives, lost_range_pct``) and more.

    options: the method's options (``hidden`` or ``architecture`` for the MLP, ``n_support`` or
    ``epsilon`` … for the SVR, ``n_coefficients`` for Fourier). search: calibrate with the exact
    collision check rebuilt from the dataset (else the oracle-free tangent bound).
    calibration: settings of the offset
    (:class:`~hybrid_collision.training.calibration.CalibrationSettings` keys: ``margin``,
    ``safety``, ``search``, ``search_seeds``, …); ``search=False`` there also skips the oracle.
    Without a grid in the dataset the held-out metrics are ``None`` (``metrics_note`` says why);
    the Fourier method needs the grid (it is fitted on it) and raises :class:`InputError`.
    """
    from hybrid_collision.jointspace.dataset import load_dataset

    if out_path is None:
        raise InputError("out_path is required: where to write the trained approximator (.npz)")
    seed = int_at_least(seed, "seed", 0)
    path = Path(dataset_path)
    dataset = load_dataset(path)
    from hybrid_collision.approximators.base import REGISTRY
    from hybrid_collision.approximators.io import _ensure_registered

    _ensure_registered()
    if dataset.grid is None and method in REGISTRY and REGISTRY[method].needs_grid:
        raise InputError(
            f"dataset {str(path)!r} has no grid: the fourier approximator is the FFT of dS on a regular grid. "
            "Re-sample it with a grid (`hybrid-collision sample … --grid N`), or use --method mlp|svr"
        )
    t0 = time.perf_counter()
    opts, settings = split_calibration(resolve_options(method, options), calibration)
    if not search:
        settings = dataclasses.replace(settings, search=False)
    oracle = dataset_oracle(dataset) if settings.search else None
    result = train_pair(dataset, method, opts, seed=seed, oracle=oracle, progress=progress, timing=timing,
                        calibration=settings)
    seconds = time.perf_counter() - t0
    approx = result.approximator
    out_path = Path(out_path)
    approx.save(out_path)
    summary = {
        "method": approx.method,
        "architecture": approx.architecture,
        "n_params": int(approx.n_params),
        "rmse": None,
        "offset": float(approx.offset),
        "false_negatives": None,
        "lost_range_pct": None,
        "path": str(out_path),
        "dataset": str(path),
        "pair": dataset.meta.get("pair"),
        "seed": int(seed),
        "seconds": seconds,
        "options": {k: v for k, v in opts.items() if k not in ("box", "periodic", "progress")},
        "calibration": result.calibration.to_dict(),
        "calibration_settings": settings.to_dict(),
    }
    summary.update(approx.fit_summary())
    if result.metrics is not None:
        m = result.metrics.to_dict()
        summary.update({k: m[k] for k in ("rmse", "false_negatives", "lost_range_pct")})
        summary["metrics"] = m
    else:
        summary["metrics"] = None
        summary["metrics_note"] = (
            "the dataset has no held-out grid, so RMSE, false negatives and lost range are not measured; "
            "re-sample it with a grid to get them"
        )
    return json_safe(summary)
