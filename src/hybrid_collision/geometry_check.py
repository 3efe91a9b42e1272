"""Compare two collision geometry models of one robot: a loader's against the URDF's own.

A robot loader (example-robot-data's ``panda_collision``, for one) may edit the collision geometry
after reading the URDF: replace cylinders by capsules, drop spheres. Such an edit is a different
robot for a collision model (coal's ``Capsule(radius, lz)`` takes the full length, so a loader that
passes the half length builds every capsule half as long). :func:`geometry_differences` names every
geometry one model has and the other lacks, so a loader's edit is reported, never inherited unseen.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pinocchio as pin

__all__ = ["describe_geometry", "geometry_differences"]

#: Sizes and placements are compared after rounding to this many decimals (metres).
_DECIMALS = 9


def _numbers(values) -> tuple[float, ...]:
    return tuple(float(x) for x in np.round(np.asarray(values, dtype=float).ravel(), _DECIMALS) + 0.0)


def describe_geometry(obj: pin.GeometryObject) -> str:
    """One collision geometry as text: its shape and size (or mesh file and scale) and its
    placement in its parent joint; equal text ⇔ the same solid on the same joint."""
    import coal

    geom = obj.geometry
    if isinstance(geom, coal.Box):
        shape = f"Box(half sides {_numbers(geom.halfSide)})"
    elif isinstance(geom, (coal.Cylinder, coal.Capsule, coal.Cone)):
        shape = f"{type(geom).__name__}(radius {_numbers([geom.radius])[0]}, half length {_numbers([geom.halfLength])[0]})"
    elif isinstance(geom, coal.Sphere):
        shape = f"Sphere(radius {_numbers([geom.radius])[0]})"
    elif obj.meshPath:
        shape = f"mesh {obj.meshPath!r} scale {_numbers(obj.meshScale)}"
    else:
        shape = type(geom).__name__
    place = obj.placement
    return f"{shape} at {_numbers(place.translation)} rotation {_numbers(place.rotation)}"


def geometry_differences(model: pin.Model, reference: pin.GeometryModel, candidate: pin.GeometryModel) -> list[str]:
    """What ``candidate`` changes against ``reference`` (both on ``model``): one line per geometry
    present in one and not in the other, per joint, with its object name. Empty when they agree."""
    lines: list[str] = []
    joints = sorted({int(g.parentJoint) for g in reference.geometryObjects}
                    | {int(g.parentJoint) for g in candidate.geometryObjects})
    for joint in joints:
        ref = [g for g in reference.geometryObjects if int(g.parentJoint) == joint]
        cand = [g for g in candidate.geometryObjects if int(g.parentJoint) == joint]
        ref_count = Counter(describe_geometry(g) for g in ref)
        cand_count = Counter(describe_geometry(g) for g in cand)
        where = f"joint {model.names[joint]!r}"
        for text, n in (ref_count - cand_count).items():
            names = [g.name for g in ref if describe_geometry(g) == text][:n]
            lines.append(f"{where}: the URDF's {', '.join(names)} = {text} is missing or changed")
        for text, n in (cand_count - ref_count).items():
            names = [g.name for g in cand if describe_geometry(g) == text][:n]
            lines.append(f"{where}: the loader's {', '.join(names)} = {text} is not in the URDF")
    return lines
