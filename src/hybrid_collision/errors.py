"""Error types. Every bad input raises a ``ValueError`` subclass naming the culprit and the fix."""

from __future__ import annotations


class HybridCollisionError(ValueError):
    """Base class of every error raised for bad input by hybrid-collision."""


class RobotError(HybridCollisionError):
    """Unknown robot, missing URDF/SRDF/mesh, unsupported joint, unknown body or joint name."""


class ConfigError(HybridCollisionError):
    """Invalid collision config (TOML): unknown key, wrong type, unknown pair or body."""


class InputError(HybridCollisionError):
    """Bad numeric input: wrong shape, NaN or inf."""


class ModelFileError(HybridCollisionError):
    """Corrupt, truncated, tampered or incompatible file (dataset, approximator, model)."""
