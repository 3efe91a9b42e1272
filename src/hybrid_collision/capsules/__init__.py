"""Capsules: segment–segment closest points, capsule distance, conservative capsule fitting (one or
several capsules per body)."""

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.fit import (
    coverage_margin,
    fit_body_capsules,
    fit_capsule,
    fit_capsules,
    pca_capsule,
    union_coverage_margin,
    union_volume,
)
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
    "fit_body_capsules",
    "fit_capsule",
    "fit_capsules",
    "pca_capsule",
    "point_segment_distance",
    "segment_closest_points",
    "union_coverage_margin",
    "union_volume",
]
