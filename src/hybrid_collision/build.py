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
