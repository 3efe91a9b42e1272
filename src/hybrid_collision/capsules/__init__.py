"""Capsules: segment–segment closest points, capsule distance, conservative capsule fitting."""

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.fit import coverage_margin, fit_capsule, pca_capsule
from hybrid_collision.capsules.segment import (
    CapsuleDistance,
    NumpyOps,
    SegmentClosestPoints,
    capsule_distance,
    closest_parameters,
    contact_normal,
    point_segment_distance,
    segment_closest_points,
)

__all__ = [
    "Capsule",
    "CapsuleDistance",
    "NumpyOps",
    "SegmentClosestPoints",
    "capsule_distance",
    "closest_parameters",
    "contact_normal",
    "coverage_margin",
    "fit_capsule",
    "pca_capsule",
    "point_segment_distance",
    "segment_closest_points",
]
