"""Shared helpers of the benchmark scripts: the machine, a median timer (the package's own)."""

from hybrid_collision.codegen.bench import median_seconds
from hybrid_collision.codegen.timing import machine_name as machine

__all__ = ["machine", "median_seconds"]
