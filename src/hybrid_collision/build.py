"""The whole pipeline: config → fitted capsules, sampled datasets, trained and calibrated
approximators → :class:`HybridCollisionModel` (DESIGN §5)."""

from __future__ import annotations

import numpy as np

from hybrid_collision.capsules.bodies import body_capsules
from hybrid_collision.capsules.model import CapsulePair
from hybrid_collision.config import CollisionConfig, validate_against_robot
from hybrid_collision.model import HybridCollisionModel, LearnedPair, PairGains


def pair_gains(config: CollisionConfig) -> PairGains:
    """Per-pair d0, ke, kv in the model's pair order (capsule pairs, then joint-space pairs)."""
    gains = [p.gains for p in config.capsule_pairs] + [p.gains for p in config.joint_space_pairs]
    return PairGains(
        d0=np.array([g.d0 for g in gains]), ke=np.array([g.ke for g in gains]), kv=np.array([g.kv for g in gains])
    )


def assemble_model(config: CollisionConfig, robot, capsules, learned: list[LearnedPair], info=None):
    """A model from its parts, gains and torque limit from the config."""
    return HybridCollisionModel(
        name=config.name,
        robot=robot,
        robot_source=config.robot,
        capsule_pairs=[CapsulePair(p.body_a, p.body_b) for p in config.capsule_pairs],
        capsules=capsules,
        learned_pairs=learned,
        gains=pair_gains(config),
        torque_limit=config.torque_limit,
        info=info,
    )


def build_capsule_model(config: CollisionConfig, robot=None) -> HybridCollisionModel:
    """The capsule pairs of a config alone (no sampling, no training): fast."""
    from dataclasses import replace

    robot = robot or config.robot.load()
    validate_against_robot(config, robot)
    capsule_config = replace(config, joint_space_pairs=())
    return assemble_model(capsule_config, robot, body_capsules(robot, config), [])


def _log(progress: bool | None, message: str) -> None:
    import sys

    if progress or (progress is None and sys.stderr.isatty()):
        print(message, file=sys.stderr, flush=True)


def build_model(
    config: CollisionConfig | str,
    seed: int = 0,
    *,
    jobs: int = 1,
    progress: bool | None = None,
    datasets: dict | None = None,
    calibration_search: bool = True,
) -> HybridCollisionModel:
    """Fit the capsules, sample every joint-space pair, train and calibrate its approximator,
    and assemble the model. Mirrored pairs (``mirror_of``) reuse their source's approximator.

    ``calibration_search``: refine each offset by searching, with the exact mesh oracle, for
    colliding configurations the approximator predicts free (slower, smaller lost range); without
    it the offset rests on the sampled points and the tangent margin alone.
    ``datasets`` may hold already-sampled datasets by pair name (they are not re-sampled);
    the sampled and trained results per pair are recorded in ``model.info``, with the defaults
    taken from the joint limits (``info["pairs"][name]["defaults"]``). The config is checked
    against the robot (:func:`validate_against_robot`) before anything is fitted or sampled.
    """
    import time

    from hybrid_collision.config import load_config
    from hybrid_collision.learning import pair_oracle, recalibrate_mirrored, sample_pair, train_pair

    if not isinstance(config, CollisionConfig):
        config = load_config(config)
    robot = config.robot.load()
    defaults = validate_against_robot(config, robot)
    start = time.perf_counter()
    capsules = body_capsules(robot, config)
    _log(progress, f"capsules: {len(capsules)} bodies fitted ({time.perf_counter() - start:.1f} s)")
    trained: dict[str, object] = {}
    info: dict = {"seed": seed, "pairs": {}}
    for pair in config.joint_space_pairs:
        if pair.mirror_of is not None:
            continue
        t = time.perf_counter()
        dataset = (datasets or {}).get(pair.name) or sample_pair(robot, pair, seed=seed, jobs=jobs, progress=progress)
        t_sample = time.perf_counter() - t
        result = train_pair(dataset, pair.approximator.method, pair.approximator.options, seed=seed,
                            oracle=pair_oracle(robot, pair) if calibration_search else None,
                            progress=bool(progress))
        trained[pair.name] = result.approximator
        summary = result.summary()
        summary.update(sample_seconds=t_sample, train_seconds=time.perf_counter() - t - t_sample,
                       oracle_calls=dataset.meta.get("oracle_calls"), defaults=defaults[pair.name])
        info["pairs"][pair.name] = summary
        lost = result.metrics.lost_range_pct if result.metrics else float("nan")
        fn = result.metrics.false_negatives if result.metrics else -1
        _log(progress, f"{pair.name}: {result.approximator.architecture}, offset {result.calibration.offset:.4f} rad, "
                       f"lost range {lost:.2f} %, grid false negatives {fn} "
                       f"(sample {t_sample:.1f} s, train {summary['train_seconds']:.1f} s)")
    by_name = {pair.name: pair for pair in config.joint_space_pairs}
    for pair in config.joint_space_pairs:
        if pair.mirror_of is None:
            continue
        t = time.perf_counter()
        # a mirrored pair is recalibrated with its source's calibration settings
        source_settings = by_name[pair.mirror_of].approximator.options.get("calibration")
        dataset = (datasets or {}).get(pair.name) or sample_pair(robot, pair, seed=seed, jobs=jobs, progress=progress)
        result = recalibrate_mirrored(trained[pair.mirror_of], dataset, pair.mirror_signs,
                                      oracle=pair_oracle(robot, pair, pair.mirror_signs) if calibration_search else None,
                                      seed=seed, calibration=source_settings)
        trained[pair.name] = result.approximator
        info["pairs"][pair.name] = {**result.summary(), "mirror_of": pair.mirror_of,
                                    "sample_seconds": time.perf_counter() - t, "defaults": defaults[pair.name]}
        _log(progress, f"{pair.name}: mirror of {pair.mirror_of}, own offset {result.calibration.offset:.4f} rad")
    learned = []
    for pair in config.joint_space_pairs:
        signs = np.array(pair.mirror_signs, dtype=float) if pair.mirror_of else np.ones(len(pair.joints))
        learned.append(LearnedPair(
            name=pair.name, joints=tuple(pair.joints),
            indices=np.array([robot.joint_index(j) for j in pair.joints], dtype=int),
            signs=signs, approximator=trained[pair.name], source=pair.mirror_of or pair.name,
        ))
    info["build_seconds"] = time.perf_counter() - start
    return assemble_model(config, robot, capsules, learned, info=info)
