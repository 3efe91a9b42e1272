"""One close pair, end to end: config → dataset (paper §III-B) → fitted, conservatively
calibrated approximator (§III-C, §V-A) → metrics (DESIGN §10)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid_collision.approximators import (
    Calibration,
    Metrics,
    calibrate_offset,
    evaluate_metrics,
    make_approximator,
    surface_weights,
)
from hybrid_collision.config import JointSpacePairConfig
from hybrid_collision.errors import ConfigError
from hybrid_collision.jointspace.dataset import JointSpaceDataset, sample_dataset
from hybrid_collision.jointspace.pair import JointSpacePair

#: Options of the ``approximator`` table used by the pipeline itself (the rest go to the method).
PIPELINE_OPTIONS = {"weighting", "weight_scale", "weight_power", "margin", "safety"}


@dataclass
class TrainedPair:
    """A fitted and calibrated approximator with its calibration and held-out metrics."""

    approximator: object
    calibration: Calibration
    metrics: Metrics | None

    def summary(self) -> dict:
        out = {"calibration": self.calibration.to_dict()}
        if self.metrics is not None:
            out["metrics"] = self.metrics.to_dict()
        return out


def pair_from_config(robot, cfg: JointSpacePairConfig) -> JointSpacePair:
    """The :class:`JointSpacePair` described by a config entry."""
    q_rest = np.zeros(robot.nq)
    for joint, value in cfg.q_rest.items():
        q_rest[robot.joint_index(joint)] = value
    return JointSpacePair(
        robot, list(cfg.bodies_a), list(cfg.bodies_b), list(cfg.joints),
        box=np.array(cfg.box), q_rest=q_rest, name=cfg.name,
    )


def sample_pair(robot, cfg: JointSpacePairConfig, *, seed: int = 0, jobs: int = 1, grid: bool = True,
                progress: bool | None = None, n_random: int | None = None, n_surface: int | None = None,
                grid_resolution: int | None = None) -> JointSpaceDataset:
    """Sample the dataset of a config's joint-space pair (sizes from the config unless given)."""
    return sample_dataset(
        pair_from_config(robot, cfg),
        n_random=cfg.n_random if n_random is None else n_random,
        n_surface=cfg.n_surface if n_surface is None else n_surface,
        seed=seed,
        tolerance=cfg.tolerance,
        jobs=jobs,
        grid=(cfg.grid if grid_resolution is None else grid_resolution) if grid else None,
        progress=progress,
    )


def _calibrate_and_score(approx, dataset: JointSpaceDataset, signs: np.ndarray, margin, safety, timing) -> TrainedPair:
    """Conservative offset from the dataset's colliding points (mapped by ``signs`` into the
    approximator's coordinates) and metrics on its grid."""
    colliding = np.vstack([dataset.q[dataset.in_collision & ~dataset.is_surface], dataset.surface_inside])
    calibration = calibrate_offset(
        approx, colliding * signs, surface=dataset.surface * signs, surface_normal=dataset.surface_normal * signs,
        margin=margin, safety=safety,
    )
    metrics = None
    if dataset.grid is not None:
        grid = dataset.grid
        q_grid = grid.q * signs
        metrics = evaluate_metrics(
            approx, q_grid, grid.d.reshape(-1), grid.in_collision.reshape(-1),
            q_grid, grid.in_collision.reshape(-1), timing=timing,
        )
    return TrainedPair(approx, calibration, metrics)


def recalibrate_mirrored(source_approximator, dataset: JointSpaceDataset, signs, *, margin: str = "auto",
                         safety: float = 2.0) -> TrainedPair:
    """Reuse a trained approximator on a mirrored pair (``d(q) = f(signs · q)``) with that pair's
    own conservative offset, computed from its own exact colliding points: the meshes of mirrored
    legs are only nearly symmetric, so an offset cannot be carried over."""
    from hybrid_collision.approximators import approximator_from_state

    meta, arrays = source_approximator.to_state()
    approx = approximator_from_state(meta, arrays, "mirrored approximator")
    return _calibrate_and_score(approx, dataset, np.asarray(signs, dtype=float), margin, safety, timing=False)


def train_pair(dataset: JointSpaceDataset, method: str = "mlp", options: dict | None = None, *,
               seed: int = 0, progress: bool = False, timing: bool = False) -> TrainedPair:
    """Fit ``method`` on the dataset, calibrate it conservatively on its colliding points, the
    colliding bracket ends and the surface samples, and score it on the dataset's grid."""
    options = dict(options or {})
    weighting = options.pop("weighting", "surface")
    scale = options.pop("weight_scale", 0.05)
    power = options.pop("weight_power", 1.0)
    margin = options.pop("margin", "auto")
    safety = options.pop("safety", 2.0)
    if weighting not in ("surface", "none"):
        raise ConfigError(f"approximator.weighting must be 'surface' or 'none', got {weighting!r}")
    meta = dataset.meta
    if method in ("mlp", "svr"):
        options.setdefault("seed", seed)
    if method == "mlp":
        options.setdefault("progress", progress)
    approx = make_approximator(method, periodic=meta["periodic"], box=meta["box"], **options)
    if method == "fourier":
        if dataset.grid is None:
            raise ConfigError("the fourier approximator is fitted on the dataset's grid: sample it with a grid")
        approx.fit(dataset.grid.q, dataset.grid.d.reshape(-1))
    else:
        weights = surface_weights(dataset.d, scale, power) if weighting == "surface" else None
        approx.fit(dataset.q, dataset.d, sample_weight=weights)
    return _calibrate_and_score(approx, dataset, np.ones(dataset.q.shape[1]), margin, safety, timing)
