"""One close pair, end to end: config → dataset (paper §III-B) → fitted, conservatively
calibrated approximator (§III-C, §V-A) → metrics (DESIGN §10)."""

from __future__ import annotations

import numpy as np

from hybrid_collision.approximators import calibrate_offset, evaluate_metrics
from hybrid_collision.approximators.pipeline import TrainResult, fit_dataset
from hybrid_collision.config import JointSpacePairConfig
from hybrid_collision.jointspace.dataset import JointSpaceDataset, sample_dataset
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.pair import JointSpacePair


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


def pair_oracle(robot, cfg: JointSpacePairConfig, signs=None):
    """Exact mesh collision check ``q (N, k) → bool (N,)`` of a config's pair, optionally in
    mirrored coordinates (``signs · q``); used by the calibration search."""
    oracle = CollisionOracle(pair_from_config(robot, cfg))
    if signs is None:
        return oracle.in_collision
    signs = np.asarray(signs, dtype=float)
    return lambda q: oracle.in_collision(np.asarray(q) * signs)


def train_pair(dataset: JointSpaceDataset, method: str = "mlp", options: dict | None = None, *,
               seed: int = 0, oracle=None, progress: bool = False, timing: bool = False) -> TrainResult:
    """Fit ``method`` on the dataset, calibrate it conservatively (colliding samples, the
    colliding bracket ends, the surface, and a search with the exact ``oracle`` if given) and
    score it on the dataset's held-out grid."""
    return fit_dataset(dataset, method, options, oracle=oracle, seed=seed, progress=progress, timing=timing)


def recalibrate_mirrored(source_approximator, dataset: JointSpaceDataset, signs, *, oracle=None,
                         seed: int = 0) -> TrainResult:
    """Reuse a trained approximator on a mirrored pair (``d(q) = f(signs · q)``) with that pair's
    own conservative offset, from its own exact colliding points: the meshes of mirrored legs are
    only nearly symmetric (0.13 mm on Solo12), so an offset cannot be carried over.
    ``oracle``: the mirrored pair's exact check in the approximator's coordinates."""
    from hybrid_collision.approximators import approximator_from_state

    signs = np.asarray(signs, dtype=float)
    meta, arrays = source_approximator.to_state()
    approx = approximator_from_state(meta, arrays, "mirrored approximator")
    n_random = dataset.n_random
    colliding = dataset.in_collision[:n_random]
    q_coll = np.vstack([dataset.q[:n_random][colliding], dataset.surface_inside]) * signs
    d_coll = np.concatenate([dataset.d[:n_random][colliding], np.zeros(len(dataset.surface_inside))])
    calibration = calibrate_offset(
        approx, q_coll, d_collide=d_coll, surface=dataset.surface * signs,
        surface_tolerance=float(dataset.meta.get("tolerance", 0.0)), oracle=oracle, seed=seed,
    )
    metrics = None
    if dataset.grid is not None:
        q_grid = dataset.grid.q * signs
        d_grid, c_grid = dataset.grid.d.reshape(-1), dataset.grid.in_collision.reshape(-1)
        metrics = evaluate_metrics(approx, q_grid, d_grid, c_grid, q_grid, c_grid, timing=False)
    return TrainResult(approx, calibration, metrics)
