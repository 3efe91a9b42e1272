"""hybrid-collision: smooth, conservative self-collision distances, Jacobians, safety torque and C code."""

from hybrid_collision.errors import (
    ConfigError,
    HybridCollisionError,
    InputError,
    ModelFileError,
    RobotError,
)
from hybrid_collision.robot import Robot, load_robot

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "HybridCollisionError",
    "InputError",
    "ModelFileError",
    "Robot",
    "RobotError",
    "load_robot",
]
