"""Continuous and mimic joints: the fixed-base Pinocchio model rewritten so that ``q`` holds one
coordinate per independent joint.

* A **continuous** joint (Pinocchio's unbounded revolute ``JointModelRUBX/RUBY/RUBZ`` and
  ``JointModelRevoluteUnboundedUnaligned``: nq = 2, (cos θ, sin θ)) becomes the bounded revolute
  joint of the same axis with limits [−π, π]: its coordinate is the angle θ, and every angle is
  reachable, so a box over it spans one turn and wraps (periodic).
* A **mimic** joint (URDF ``<mimic joint="leader" multiplier="m" offset="o"/>``) becomes
  Pinocchio's ``JointModelMimic`` (nq = nv = 0): it follows ``m · leader + o``, Pinocchio's
  kinematics and Jacobians add its motion to the leader's column.

The rewritten model keeps every joint id, joint placement, inertia and frame (so a geometry
model's ``parentJoint``/``parentFrame`` ids stay valid); only the configuration layout changes.
:class:`FullConfiguration` maps a q of the model as loaded (Pinocchio's own layout, floating base
and (cos, sin) pairs included) to the robot's q.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hybrid_collision.errors import InputError, RobotError

#: Pinocchio's short name of a mimic joint.
MIMIC = "JointModelMimic"

#: Unbounded revolute joints and the bounded joint of the same axis that replaces them.
_BOUNDED = {
    "JointModelRUBX": pin.JointModelRX,
    "JointModelRUBY": pin.JointModelRY,
    "JointModelRUBZ": pin.JointModelRZ,
}
CONTINUOUS = (*_BOUNDED, "JointModelRevoluteUnboundedUnaligned")

#: Arrays of a ``pin.Model`` with one entry per velocity (unchanged by the rewrite) and per
#: configuration coordinate (converted).
_V_ARRAYS = ("armature", "rotorInertia", "rotorGearRatio", "damping", "lowerDryFrictionLimit",
             "upperDryFrictionLimit", "lowerEffortLimit", "upperEffortLimit", "lowerVelocityLimit",
             "upperVelocityLimit")
_Q_ARRAYS = ("lowerPositionLimit", "upperPositionLimit", "positionLimitMargin")

#: A (cos θ, sin θ) pair of a full q whose norm is this far from 1 is refused.
COS_SIN_TOLERANCE = 1e-6


@dataclass(frozen=True)
class MimicJoint:
    """A joint that follows another: ``follower = multiplier · leader + offset`` (not in q)."""

    follower: str
    leader: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class FullConfiguration:
    """Where each coordinate of the robot's q sits in a q of the model as loaded (``nq`` values,
    Pinocchio's layout): joint ``i`` at ``index[i]``, as the pair (cos θ, sin θ) at
    ``index[i], index[i] + 1`` if ``cos_sin[i]``. Everything else (a floating base, the mimic
    joints' own coordinates) is not read."""

    nq: int
    index: tuple[int, ...]
    cos_sin: tuple[bool, ...]
    joint_names: tuple[str, ...] = ()

    @property
    def is_suffix(self) -> bool:
        """The robot's q is the last ``len(index)`` entries of the full q (no continuous or mimic joint)."""
        n = len(self.index)
        return not any(self.cos_sin) and self.index == tuple(range(self.nq - n, self.nq))

    def actuated(self, full: np.ndarray, name: str = "q") -> np.ndarray:
        """(..., nq) full configurations → (..., n) robot configurations (angles of continuous joints)."""
        full = np.asarray(full, dtype=float)
        index = np.asarray(self.index, dtype=int)
        out = full[..., index].copy()
        pairs = np.flatnonzero(np.asarray(self.cos_sin, dtype=bool))
        if pairs.size:
            c, s = full[..., index[pairs]], full[..., index[pairs] + 1]
            norm = c * c + s * s
            bad = np.abs(norm - 1.0) > COS_SIN_TOLERANCE
            if np.any(bad):
                k = int(pairs[np.argwhere(bad)[0][-1]])
                joint = self.joint_names[k] if self.joint_names else f"#{k}"
                raise InputError(
                    f"{name}: entries {self.index[k]}, {self.index[k] + 1} of the full configuration are the "
                    f"(cos θ, sin θ) of continuous joint {joint!r}, but cos² + sin² = {float(norm[bad].flat[0]):.6g}, "
                    "not 1; normalise them (pinocchio.normalize) or pass the angles: one value per joint of q"
                )
            out[..., pairs] = np.arctan2(s, c)
        return out

    def describe(self) -> dict:
        return {"nq": self.nq, "index": list(self.index), "cos_sin": list(self.cos_sin)}

    @classmethod
    def from_description(cls, value: dict) -> "FullConfiguration":
        return cls(nq=int(value["nq"]), index=tuple(int(i) for i in value["index"]),
                   cos_sin=tuple(bool(c) for c in value["cos_sin"]))


# ----------------------------------------------------------------------------------------------
# continuous joints


def _unaligned_axis(joint) -> np.ndarray:
    """The unit axis of a revolute joint model that does not expose it (rotation by 1 rad, log)."""
    probe = pin.Model()
    probe.addJoint(0, joint, pin.SE3.Identity(), "probe")
    data = probe.createData()
    q = pin.neutral(probe)
    q[:] = (math.cos(1.0), math.sin(1.0)) if probe.nq == 2 else 1.0
    pin.forwardKinematics(probe, data, q)
    return np.asarray(pin.log3(data.oMi[1].rotation), dtype=float).ravel()


def _bounded_joint(joint):
    short = joint.shortname()
    if short in _BOUNDED:
        return _BOUNDED[short]()
    return pin.JointModelRevoluteUnaligned(_unaligned_axis(joint))


def convert_configuration(q_old: np.ndarray, old: pin.Model, new: pin.Model) -> np.ndarray:
    """A configuration of ``old`` in the layout of ``new`` (same joints, continuous ones bounded):
    (cos θ, sin θ) → θ, other coordinates copied."""
    out = np.zeros(new.nq)
    for j in range(1, old.njoints):
        a, b = old.joints[j], new.joints[j]
        if b.nq == 0:
            continue
        if a.nq == 2 and b.nq == 1:
            out[b.idx_q] = math.atan2(q_old[a.idx_q + 1], q_old[a.idx_q])
        else:
            out[b.idx_q:b.idx_q + b.nq] = q_old[a.idx_q:a.idx_q + a.nq]
    return out


def bound_continuous_joints(model: pin.Model) -> tuple[pin.Model, list[str]]:
    """``model`` with every unbounded revolute joint replaced by the bounded revolute joint of the
    same axis (limits [−π, π]); the names of the replaced joints. Joint ids, placements, inertias,
    frames, velocity-sized arrays and reference configurations are kept."""
    ids = [j for j in range(1, model.njoints) if model.joints[j].shortname() in CONTINUOUS]
    if not ids:
        return model, []
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    for j in range(1, model.njoints):
        joint = _bounded_joint(model.joints[j]) if j in ids else model.joints[j]
        jid = new.addJoint(int(model.parents[j]), joint, model.jointPlacements[j], model.names[j])
        if jid != j:
            raise RobotError(f"rebuilding the model renumbered joint {model.names[j]!r} ({j} → {jid})")
        new.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
    for frame in list(model.frames)[1:]:  # frame 0 is the universe, in every model
        new.addFrame(pin.Frame(frame), False)  # the joint inertias above already hold the frames'
    for attr in _V_ARRAYS:
        if hasattr(model, attr):
            setattr(new, attr, np.array(getattr(model, attr), dtype=float))
    for attr in _Q_ARRAYS:
        if hasattr(model, attr):
            setattr(new, attr, convert_configuration(np.array(getattr(model, attr), dtype=float), model, new))
    for j in ids:
        i = new.joints[j].idx_q
        new.lowerPositionLimit[i], new.upperPositionLimit[i] = -math.pi, math.pi
    for entry in model.referenceConfigurations:
        new.referenceConfigurations[entry.key()] = convert_configuration(np.asarray(entry.data(), dtype=float),
                                                                         model, new)
    return new, [model.names[j] for j in ids]


# ----------------------------------------------------------------------------------------------
# mimic joints


def urdf_mimic_joints(urdf) -> list[MimicJoint]:
    """The ``<mimic>`` elements of a URDF file (multiplier 1 and offset 0 by default)."""
    try:
        root = ET.parse(str(urdf)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"could not read URDF {str(urdf)!r} for its mimic joints: {exc}") from None
    out = []
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        follower, leader = joint.get("name", ""), mimic.get("joint", "")
        try:
            multiplier = float(mimic.get("multiplier", "1"))
            offset = float(mimic.get("offset", "0"))
        except ValueError:
            raise RobotError(f"URDF {str(urdf)!r}: joint {follower!r} has a <mimic> whose multiplier or offset "
                             f"is not a number ({mimic.attrib}); fix the URDF") from None
        if not leader or not (math.isfinite(multiplier) and math.isfinite(offset)):
            raise RobotError(f"URDF {str(urdf)!r}: joint {follower!r} has an invalid <mimic> {mimic.attrib}; "
                             "give joint=\"LEADER\" and finite multiplier / offset")
        out.append(MimicJoint(follower, leader, multiplier, offset))
    return out


def _resolve_chains(mimics: list[MimicJoint], label: str) -> list[MimicJoint]:
    """Followers of followers expressed in their first independent leader."""
    by_follower = {m.follower: m for m in mimics}
    out = []
    for m in mimics:
        leader, multiplier, offset, seen = m.leader, m.multiplier, m.offset, {m.follower}
        while leader in by_follower:
            if leader in seen:
                raise RobotError(f"robot {label!r}: the mimic joints {sorted(seen)} follow each other in a "
                                 "cycle; make one of them independent in the URDF")
            seen.add(leader)
            up = by_follower[leader]
            leader, multiplier, offset = up.leader, multiplier * up.multiplier, multiplier * up.offset + offset
        out.append(MimicJoint(m.follower, leader, multiplier, offset))
    return out


def apply_mimic_joints(model: pin.Model, mimics: list[MimicJoint], label: str
                       ) -> tuple[pin.Model, list[MimicJoint], list[MimicJoint]]:
    """``model`` with each follower (both joints in the model) turned into Pinocchio's mimic joint.
    Returns (model, the mimic joints applied, the ones left independent: a follower whose leader
    is not in the model, e.g. locked by a loader — sampling it freely covers every pose it takes —
    or that comes before its leader in the tree order, which Pinocchio's mimic joint cannot hold)."""
    applied, independent = [], []
    for m in _resolve_chains(mimics, label):
        if not model.existJointName(m.follower):
            continue
        if not model.existJointName(m.leader):
            independent.append(m)
            continue
        leader, follower = model.getJointId(m.leader), model.getJointId(m.follower)
        if follower < leader:
            independent.append(m)
            continue
        try:
            model = pin.transformJointIntoMimic(model, leader, follower, m.multiplier, m.offset)
        except (RuntimeError, ValueError) as exc:
            raise RobotError(
                f"robot {label!r}: joint {m.follower!r} mimics {m.leader!r} (URDF <mimic>) but Pinocchio cannot "
                f"model it ({exc}); make it an independent joint (remove the <mimic>) or fix it"
            ) from None
        applied.append(m)
    return model, applied, independent


# ----------------------------------------------------------------------------------------------


def independent_joints(model: pin.Model) -> list[int]:
    """Ids of the joints with a coordinate in q (not mimic), in q order."""
    return [j for j in range(1, model.njoints) if model.joints[j].nq > 0]


def full_configuration(loaded: pin.Model, robot_model: pin.Model) -> FullConfiguration:
    """Where the robot's coordinates are in a q of the ``loaded`` model (same joint names)."""
    index, cos_sin, names = [], [], []
    for j in independent_joints(robot_model):
        name = robot_model.names[j]
        joint = loaded.joints[loaded.getJointId(name)]
        index.append(int(joint.idx_q))
        cos_sin.append(joint.nq == 2 and robot_model.joints[j].nq == 1)
        names.append(name)
    return FullConfiguration(nq=int(loaded.nq), index=tuple(index), cos_sin=tuple(cos_sin), joint_names=tuple(names))
