"""Load a robot (example-robot-data name or URDF/SRDF) and reduce it to its fixed base.

Self-collision does not depend on the floating base, so everything here works on the
fixed-base model: ``q`` and ``v`` are the actuated joints in Pinocchio's joint order.
"""

from __future__ import annotations

import difflib
import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from hybrid_collision.errors import RobotError
from hybrid_collision.geometry_check import geometry_differences
from hybrid_collision.joint_kinds import (
    MIMIC,
    FullConfiguration,
    MimicJoint,
    apply_mimic_joints,
    bound_continuous_joints,
    full_configuration,
    independent_joints,
    urdf_mimic_joints,
)
from hybrid_collision.validation import as_finite_array

#: Joint types the collision model and the code generator support (1 configuration = 1 velocity).
SUPPORTED_JOINTS = {
    "JointModelRX": "revolute",
    "JointModelRY": "revolute",
    "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelPX": "prismatic",
    "JointModelPY": "prismatic",
    "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
}


def _did_you_mean(name: str, choices) -> str:
    close = difflib.get_close_matches(name, list(choices), n=3)
    return f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""


@dataclass
class Robot:
    """A fixed-base robot: Pinocchio model, collision geometry model (SRDF pairs applied).

    ``adjacent_links``: the link pairs its SRDF disables with ``reason="Adjacent"`` (touching by
    design); the SRDF's other entries ("Never", "Default") are sampled guesses and not kept.

    ``q`` has one coordinate per independent joint, in Pinocchio's joint order. A continuous joint
    (``continuous_joints``) is a revolute joint with limits [−π, π] whose coordinate is its angle.
    A mimic joint (``mimic_joints``, URDF ``<mimic>``) has no coordinate: it follows its leader
    (``multiplier · leader + offset``) and its motion is in the leader's Jacobian column.
    ``full_q`` says where q sits in a configuration of the model as loaded (``full_nq`` values:
    floating base, (cos θ, sin θ) per continuous joint, a value per mimic joint), which
    :meth:`actuated_q` accepts too.
    """

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    full_nq: int
    source: dict = field(default_factory=dict)
    adjacent_links: tuple[tuple[str, str], ...] = ()
    continuous_joints: tuple[str, ...] = ()
    mimic_joints: tuple[MimicJoint, ...] = ()
    full_q: FullConfiguration | None = None

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def joint_names(self) -> list[str]:
        """The joints of q, in order (mimic joints, which follow their leader, excluded)."""
        return [self.model.names[j] for j in independent_joints(self.model)]

    def mimic_of(self, joint: str) -> MimicJoint | None:
        """The mimic relation of a follower joint, or None."""
        return next((m for m in self.mimic_joints if m.follower == joint), None)

    def is_continuous(self, joint: str) -> bool:
        """A continuous (unbounded revolute) joint of the URDF: every angle reachable, periodic."""
        return joint in self.continuous_joints

    @property
    def lower_limits(self) -> np.ndarray:
        return np.array(self.model.lowerPositionLimit)

    @property
    def upper_limits(self) -> np.ndarray:
        return np.array(self.model.upperPositionLimit)

    def actuated_q(self, q, name: str = "q") -> np.ndarray:
        """Validate ``q`` and return the robot's configuration (..., n).

        ``q`` is (..., n): one value per joint of :attr:`joint_names` (angles for continuous
        joints); or (..., full nq): a configuration of the model as loaded (Pinocchio's layout),
        whose floating base is dropped, whose (cos θ, sin θ) pairs become θ = atan2(sin, cos) and
        whose mimic joints' own values are not read (they follow their leaders). When both sizes
        are equal the (n,) meaning is taken."""
        arr = as_finite_array(q, name, (self.nq, self.full_nq))
        if arr.shape[-1] == self.nq:
            return arr
        if self.full_q is None:
            return arr[..., self.full_nq - self.nq :]
        return self.full_q.actuated(arr, name)

    def joint_index(self, joint: str) -> int:
        """Index in ``q`` of a named joint."""
        if not self.model.existJointName(joint):
            raise RobotError(
                f"robot {self.name!r} has no joint {joint!r}."
                f"{_did_you_mean(joint, self.joint_names)} Known joints: {', '.join(self.joint_names)}"
            )
        mimic = self.mimic_of(joint)
        if mimic is not None:
            raise RobotError(
                f"joint {joint!r} of robot {self.name!r} follows {mimic.leader!r} (URDF <mimic>: "
                f"{joint} = {mimic.multiplier:g} · {mimic.leader} + {mimic.offset:g}): it is not a coordinate of q; "
                f"use {mimic.leader!r}"
            )
        return self.model.joints[self.model.getJointId(joint)].idx_q

    def joint_kind(self, joint: str) -> str:
        """``"revolute"`` or ``"prismatic"``."""
        self.joint_index(joint)
        return SUPPORTED_JOINTS[self.model.joints[self.model.getJointId(joint)].shortname()]

    def joint_limits(self, joint: str) -> tuple[float, float] | None:
        """The joint's position limits (lower, upper), or None when they say nothing (not finite,
        or lower ≥ upper as a URDF limit without lower/upper gives)."""
        i = self.joint_index(joint)
        lower, upper = float(self.model.lowerPositionLimit[i]), float(self.model.upperPositionLimit[i])
        if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
            return None
        return lower, upper

    def joints_between(self, bodies_a, bodies_b) -> list[str]:
        """The joints of q the placement of any body of ``bodies_a`` relative to any body of
        ``bodies_b`` depends on (those on the kinematic-tree path between their joints, a mimic
        joint replaced by its leader), in joint order."""
        moving: set[int] = set()
        for a in bodies_a:
            for b in bodies_b:
                moving.update(joints_on_path(self.model, self.body_joint(a), self.body_joint(b)))
        leaders = set()
        for j in moving:
            mimic = self.mimic_of(self.model.names[j])
            leaders.add(self.model.getJointId(mimic.leader) if mimic is not None else j)
        return [self.model.names[j] for j in sorted(leaders)]

    def adjacent_entry(self, body_a: str, body_b: str) -> tuple[str, str] | None:
        """The SRDF ``Adjacent`` link pair joining a link on ``body_a``'s joint to one on
        ``body_b``'s joint, or None."""
        joints = {self.body_joint(body_a), self.body_joint(body_b)}
        if len(joints) == 1:
            return None
        for link1, link2 in self.adjacent_links:
            if all(self.model.existFrame(link) for link in (link1, link2)):
                if {self.body_joint(link1), self.body_joint(link2)} == joints:
                    return link1, link2
        return None

    def body_names(self) -> list[str]:
        """Link (body) frame names that carry at least one collision geometry."""
        joints = {g.parentJoint for g in self.collision_model.geometryObjects}
        return [
            f.name
            for f in self.model.frames
            if f.type == pin.FrameType.BODY and f.parentJoint in joints
        ]

    def body_frame_id(self, body: str) -> int:
        """Frame id of a link (body) name, e.g. ``FL_UPPER_LEG`` or ``base_link``."""
        if not self.model.existFrame(body):
            names = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
            raise RobotError(
                f"robot {self.name!r} has no link/frame {body!r}.{_did_you_mean(body, names)} "
                "Use a link name from the URDF (see `hybrid-collision fit-capsules ROBOT`)."
            )
        return self.model.getFrameId(body)

    def body_joint(self, body: str) -> int:
        """The joint a body is rigidly attached to (0 = the fixed base)."""
        return self.model.frames[self.body_frame_id(body)].parentJoint

    def body_geometry_ids(self, body: str) -> list[int]:
        """Every collision geometry rigidly attached to the same joint as ``body``."""
        joint = self.body_joint(body)
        ids = [i for i, g in enumerate(self.collision_model.geometryObjects) if g.parentJoint == joint]
        if not ids:
            raise RobotError(
                f"body {body!r} of robot {self.name!r} carries no collision geometry "
                f"(joint {self.model.names[joint]!r}); give an explicit capsule in the config"
            )
        return ids

    def geometry_vertices(self, geometry_id: int) -> np.ndarray:
        """Vertices of one collision geometry in its parent *joint* frame (m): the mesh vertices,
        or for a primitive (box, cylinder, sphere, capsule) points whose convex hull contains it."""
        obj = self.collision_model.geometryObjects[geometry_id]
        geom = obj.geometry
        if hasattr(geom, "vertices"):
            local = np.asarray(geom.vertices(), dtype=float)
        else:
            local = primitive_hull_points(geom)
            if local is None:
                raise RobotError(
                    f"collision geometry {obj.name!r} is a {type(geom).__name__}: neither a mesh nor a "
                    "box/cylinder/sphere/capsule; give an explicit capsule for its body in the config"
                )
        if local.size == 0:
            raise RobotError(f"collision mesh of {obj.name!r} has no vertices (file {obj.meshPath!r})")
        rot, trans = obj.placement.rotation, obj.placement.translation
        return local @ rot.T + trans

    def body_geometry_vertices(self, body: str) -> list[np.ndarray]:
        """The collision vertices of a body, one (N_i, 3) array per geometry on its joint, in the
        body's link frame (the pieces :func:`~hybrid_collision.capsules.fit.fit_capsules` may
        start from)."""
        placement = self.model.frames[self.body_frame_id(body)].placement  # link in joint frame
        return [(self.geometry_vertices(i) - placement.translation) @ placement.rotation
                for i in self.body_geometry_ids(body)]

    def body_vertices(self, body: str) -> np.ndarray:
        """All collision-mesh vertices of a body (every geometry on its joint), in the body's
        link frame, stacked (N, 3)."""
        return np.vstack(self.body_geometry_vertices(body))


def _circle(radius: float, n: int = 48) -> np.ndarray:
    """Vertices (n, 2) of a regular polygon *circumscribing* the circle (it contains the circle)."""
    angles = 2 * np.pi * np.arange(n) / n
    r = radius / np.cos(np.pi / n)
    return np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)


def _sphere(radius: float, n_lat: int = 12, n_lon: int = 24) -> np.ndarray:
    """Points whose convex hull contains the sphere: latitude circles of a circumscribed
    polyhedron (each inflated so that its polygon, and the bands between circles, cover the sphere)."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    scale = 1.0 / (np.cos(np.pi / n_lon) * np.cos(np.pi / (2 * n_lat)))
    pts = []
    for phi in lat:
        ring = _circle(radius * np.cos(phi), n_lon)
        pts.append(np.column_stack([ring, np.full(n_lon, radius * np.sin(phi))]) * scale)
    return np.vstack(pts)


def primitive_hull_points(geom) -> np.ndarray | None:
    """Points (N, 3) in the primitive's own frame whose convex hull contains it, or None."""
    import coal

    if isinstance(geom, coal.Box):
        h = np.asarray(geom.halfSide, dtype=float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    if isinstance(geom, coal.Cylinder):
        ring = _circle(geom.radius)
        return np.vstack([np.column_stack([ring, np.full(len(ring), z)]) for z in (-geom.halfLength, geom.halfLength)])
    if isinstance(geom, coal.Sphere):
        return _sphere(geom.radius)
    if isinstance(geom, coal.Capsule):
        ball = _sphere(geom.radius)
        return np.vstack([ball + [0, 0, -geom.halfLength], ball + [0, 0, geom.halfLength]])
    return None


def _check_joints(model: pin.Model, name: str) -> None:
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in SUPPORTED_JOINTS and kind != MIMIC:
            raise RobotError(
                f"joint {model.names[j]!r} of robot {name!r} is a {kind}: supported are revolute "
                "(bounded or continuous) and prismatic joints (1 DoF), and mimic joints following one of them "
                "(a floating or planar joint only as the root). Lock it (make it fixed in the URDF) "
                "or replace it with a supported joint."
            )


def _independent_joints(model: pin.Model, label: str, urdf) -> tuple[pin.Model, list[str], list[MimicJoint]]:
    """The fixed-base model with continuous joints bounded to [−π, π] and the URDF's mimic joints
    following their leaders (:mod:`hybrid_collision.joint_kinds`)."""
    model, continuous = bound_continuous_joints(model)
    mimics = urdf_mimic_joints(urdf) if urdf is not None else []
    model, applied, independent = apply_mimic_joints(model, mimics, label)
    if independent:
        warnings.warn(
            f"robot {label!r}: mimic joint(s) {', '.join(m.follower for m in independent)} stay independent "
            "joints of q (their leader is not in the model, or comes after them in the joint order, which "
            "Pinocchio's mimic joints do not allow); sampling them freely covers every pose they take",
            stacklevel=3)
    return model, continuous, applied


def _fixed_base(model: pin.Model, geom: pin.GeometryModel, name: str) -> tuple[pin.Model, pin.GeometryModel]:
    """Remove a free-flyer root joint (if any), keep the geometry and its collision pairs."""
    roots = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    floating = [j for j in roots if model.joints[j].shortname() in ("JointModelFreeFlyer", "JointModelPlanar")]
    if not floating:
        return model, geom
    reduced, reduced_geom = pin.buildReducedModel(model, geom, floating, pin.neutral(model))
    return reduced, reduced_geom


def joints_on_path(model: pin.Model, joint_a: int, joint_b: int) -> list[int]:
    """Ids of the joints on the kinematic-tree path between two joints (what the relative placement
    of bodies on them depends on), in id order; the universe (0) excluded."""
    return sorted((set(model.supports[joint_a]) ^ set(model.supports[joint_b])) - {0})


def srdf_adjacent_links(srdf) -> tuple[tuple[str, str], ...]:
    """The ``disable_collisions`` entries of an SRDF file with ``reason="Adjacent"``."""
    try:
        root = ET.parse(str(srdf)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"could not read SRDF {str(srdf)!r}: {exc}") from None
    return tuple(
        (e.get("link1", ""), e.get("link2", ""))
        for e in root.iter("disable_collisions")
        if e.get("reason") == "Adjacent"
    )


#: Where an example-robot-data robot's collision geometry comes from: its URDF, read by Pinocchio's
#: URDF geometry builder (the default), or the loader's own model (checked against the URDF first).
GEOMETRY_SOURCES = ("urdf", "loader")


class GeometryWarning(UserWarning):
    """A loader's collision geometry differs from its URDF's and is used because it was asked for."""


def _from_example_robot_data(name: str, geometry: str = "urdf") -> tuple[pin.Model, pin.GeometryModel, dict, str | None, Path | None]:
    import example_robot_data as erd

    if geometry not in GEOMETRY_SOURCES:
        raise RobotError(f"geometry must be one of {', '.join(map(repr, GEOMETRY_SOURCES))}, got {geometry!r}")
    try:
        loaded = erd.robots_loader.loader(name)
    except ValueError as exc:
        known = list(getattr(erd.robots_loader, "ROBOTS", {}).keys())
        raise RobotError(
            f"unknown robot {name!r}.{_did_you_mean(name, known)} Use an example-robot-data name "
            f"(e.g. solo12, talos, panda, ur5) or load_robot(urdf=..., srdf=...). ({exc})"
        ) from None
    srdf = loaded.srdf_path if loaded.srdf_path and Path(loaded.srdf_path).is_file() else None
    source: dict = {"example_robot_data": name}
    model, geom = loaded.robot.model, loaded.robot.collision_model
    description = str(getattr(loaded, "df_path", ""))
    urdf = Path(description) if description.lower().endswith(".urdf") and Path(description).is_file() else None
    if urdf is not None:  # (None: an SDF robot, nothing to compare with)
        own = pin.buildGeomFromUrdf(model, description, pin.GeometryType.COLLISION,
                                    package_dirs=[str(Path(loaded.model_path) / ".." / "..")])
        differences = geometry_differences(model, own, geom)
        if differences and geometry == "urdf":
            _collision_pairs(model, own, srdf)
            geom = own
        elif differences:
            warnings.warn(
                f"example-robot-data's {name!r} loader edits the collision geometry of its URDF "
                f"({len(differences)} differences, first: {differences[0]}); using the loader's geometry "
                "as asked (geometry = \"urdf\" uses the URDF's own)", GeometryWarning, stacklevel=3)
        if geometry != "urdf":
            source["geometry"] = geometry
        if differences:
            source["loader_geometry_differences"] = differences
    return model, geom, source, srdf, urdf


def _collision_pairs(model: pin.Model, geom: pin.GeometryModel, srdf) -> None:
    """Every geometry pair, less those the SRDF (if any) disables."""
    geom.addAllCollisionPairs()
    if srdf is not None:
        try:
            pin.removeCollisionPairs(model, geom, str(srdf))
        except (RuntimeError, ValueError) as exc:
            raise RobotError(f"could not read SRDF {str(srdf)!r}: {exc}") from None


def _from_urdf(urdf, srdf, package_dirs) -> tuple[pin.Model, pin.GeometryModel, dict, str | None, Path]:
    urdf = Path(urdf)
    if not urdf.is_file():
        raise RobotError(f"URDF file not found: {str(urdf)!r}; check the path")
    dirs = [str(Path(p)) for p in (package_dirs or [])] or [str(urdf.parent)]
    for d in dirs:
        if not Path(d).is_dir():
            raise RobotError(f"package directory not found: {d!r}; check package_dirs")
    try:
        model = pin.buildModelFromUrdf(str(urdf))
        geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION, package_dirs=dirs)
    except (RuntimeError, ValueError) as exc:
        raise RobotError(
            f"could not load URDF {str(urdf)!r} (a mesh missing or package_dirs wrong?): {exc}"
        ) from None
    source = {"urdf": str(urdf), "package_dirs": dirs}
    if srdf is not None:
        srdf = Path(srdf)
        if not srdf.is_file():
            raise RobotError(f"SRDF file not found: {str(srdf)!r}; check the path")
        source["srdf"] = str(srdf)
    _collision_pairs(model, geom, srdf)
    return model, geom, source, None if srdf is None else str(srdf), urdf


def load_robot(name: str | None = None, *, urdf=None, srdf=None, package_dirs=None,
               geometry: str = "urdf") -> Robot:
    """Load a robot by example-robot-data name, or from a URDF (+ optional SRDF, package dirs).

    The result is the fixed-base robot: a free-flyer root joint is removed. ``geometry``
    (example-robot-data only): ``"urdf"`` takes the collision geometry from the robot's URDF as
    Pinocchio's builder reads it; ``"loader"`` keeps the loader's, with a :class:`GeometryWarning`
    when it differs from the URDF's. The differences, if any, are in
    ``robot.source["loader_geometry_differences"]``.
    """
    if (name is None) == (urdf is None):
        raise RobotError("give either a robot name (e.g. 'solo12') or urdf=PATH, not both or neither")
    if name is not None:
        model, geom, source, srdf_path, urdf_path = _from_example_robot_data(name, geometry)
        label = name
    else:
        model, geom, source, srdf_path, urdf_path = _from_urdf(urdf, srdf, package_dirs)
        label = Path(urdf).stem
    full_nq = model.nq
    fixed, fixed_geom = _fixed_base(model, geom, label)
    fixed, continuous, mimics = _independent_joints(fixed, label, urdf_path)
    _check_joints(fixed, label)
    adjacent = srdf_adjacent_links(srdf_path) if srdf_path is not None else ()
    return Robot(name=label, model=fixed, collision_model=fixed_geom, full_nq=full_nq, source=source,
                 adjacent_links=adjacent, continuous_joints=tuple(continuous), mimic_joints=tuple(mimics),
                 full_q=full_configuration(model, fixed))


def load_robot_from_source(source: dict) -> Robot:
    """The robot a ``Robot.source`` dict (as stored in datasets and model files) describes."""
    if "example_robot_data" in source:
        return load_robot(source["example_robot_data"], geometry=source.get("geometry", "urdf"))
    return load_robot(urdf=source["urdf"], srdf=source.get("srdf"), package_dirs=source.get("package_dirs"))
