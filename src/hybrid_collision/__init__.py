"""hybrid-collision: smooth, conservative self-collision distances, Jacobians, safety torque and C code."""

from hybrid_collision.errors import (
    ConfigError,
    HybridCollisionError,
    InputError,
    ModelFileError,
    RobotError,
)
from hybrid_collision.config import CollisionConfig, load_config
from hybrid_collision.result import CollisionResult
from hybrid_collision.robot import Robot, load_robot
from hybrid_collision import config

__version__ = "0.1.0"

__all__ = [
    "CollisionConfig",
    "CollisionResult",
    "load_config",
    "config",
    "ConfigError",
    "HybridCollisionError",
    "InputError",
    "ModelFileError",
    "Robot",
    "RobotError",
    "load_robot",
]
