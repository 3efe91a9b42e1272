"""An SRDF's reference poses (``<group_state>`` entries: "standing", "half_sitting", "ready", …).

A group state names joints and their values::

    <group_state name="standing" group="all_legs">
        <joint name="root_joint" value="0. 0. 0.235 0. 0. 0. 1." />
        <joint name="FL_HAA" value="0.1" />
    </group_state>

:func:`read_group_states` parses them (a malformed file is a :class:`RobotError` naming it);
:func:`pose_configuration` maps one onto a robot's actuated ``q``: the joints it names take its
values, the others keep a given rest configuration, and names the robot has no joint for (a
floating base the fixed-base robot dropped, a joint of another variant) are listed as ignored.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hybrid_collision.errors import RobotError


@dataclass(frozen=True)
class GroupState:
    """One ``<group_state>``: its name, group, and the values per joint name, as written."""

    name: str
    group: str
    values: dict[str, tuple[float, ...]] = field(default_factory=dict)
    path: str = ""


def _numbers(text: str | None, path: str, state: str, joint: str) -> tuple[float, ...]:
    if text is None or not text.split():
        raise RobotError(f"SRDF {path!r}: group_state {state!r}, joint {joint!r} has no value; "
                         'give value="<number>" (a floating joint: its numbers separated by spaces)')
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise RobotError(f"SRDF {path!r}: group_state {state!r}, joint {joint!r} has value {text!r}, "
                         "not numbers; give value=\"<number>\"") from None
    if not all(math.isfinite(v) for v in values):
        raise RobotError(f"SRDF {path!r}: group_state {state!r}, joint {joint!r} has a non-finite value {text!r}")
    return values


def read_group_states(srdf) -> list[GroupState]:
    """The ``<group_state>`` entries of an SRDF file, in file order (none: an empty list).

    A file that cannot be read or parsed, a state without a name, a state named twice, a joint
    without a name, named twice in one state, or with a value that is not numbers raise
    :class:`RobotError` naming the file (and the state and joint).
    """
    path = str(srdf)
    if not Path(path).is_file():
        raise RobotError(f"SRDF file not found: {path!r}; check the path")
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotError(f"could not read SRDF {path!r}: {exc}; fix the XML (or leave the SRDF out)") from None
    states: list[GroupState] = []
    for number, element in enumerate(root.iter("group_state"), start=1):
        name = (element.get("name") or "").strip()
        if not name:
            raise RobotError(f"SRDF {path!r}: group_state number {number} has no name; give it name=\"...\"")
        if any(s.name == name for s in states):
            raise RobotError(f"SRDF {path!r}: two group_state entries are named {name!r}; rename one")
        values: dict[str, tuple[float, ...]] = {}
        for joint in element.iter("joint"):
            joint_name = (joint.get("name") or "").strip()
            if not joint_name:
                raise RobotError(f"SRDF {path!r}: group_state {name!r} has a joint without a name; "
                                 'give it name="..."')
            if joint_name in values:
                raise RobotError(f"SRDF {path!r}: group_state {name!r} names joint {joint_name!r} twice; keep one")
            values[joint_name] = _numbers(joint.get("value"), path, name, joint_name)
        states.append(GroupState(name=name, group=(element.get("group") or "").strip(), values=values, path=path))
    return states


def pose_configuration(state: GroupState, robot, q_rest: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """(q, ignored): the state on ``robot``'s actuated joints — the joints it names take its value,
    every other joint its ``q_rest`` value — and the state's joint names the robot has no joint for.

    A joint of the robot given more than one number is a :class:`RobotError` (only 1-DoF joints
    are supported, ``robot.SUPPORTED_JOINTS``).
    """
    q = np.array(q_rest, dtype=float, copy=True)
    if q.shape != (robot.nq,):
        raise RobotError(f"q_rest must be one configuration of {robot.nq} joints, got shape {q.shape}")
    known = set(robot.joint_names)
    ignored = []
    for joint, values in state.values.items():
        if joint not in known:
            ignored.append(joint)
            continue
        if len(values) != 1:
            raise RobotError(f"SRDF {state.path!r}: group_state {state.name!r} gives joint {joint!r} "
                             f"{len(values)} values; it is a 1-DoF joint of robot {robot.name!r}, give one")
        q[robot.joint_index(joint)] = values[0]
    return q, ignored


def robot_srdf_path(robot) -> str | None:
    """The SRDF a robot was loaded with: its ``source["srdf"]`` (URDF robots), else the
    example-robot-data loader's file for its name, else None."""
    path = getattr(robot, "srdf_path", None) or robot.source.get("srdf")
    if path:
        return str(path)
    name = robot.source.get("example_robot_data")
    if name is None:
        return None
    from os.path import join

    from example_robot_data.robots_loader import ROBOTS, getModelPath

    loader = ROBOTS.get(name)
    if loader is None or not loader.srdf_filename:
        return None
    description = join(loader.path, loader.urdf_subpath, loader.urdf_filename or loader.sdf_filename)
    try:
        model_path = loader.model_path or getModelPath(description)
    except OSError:
        return None
    path = join(model_path, loader.path, loader.srdf_subpath, loader.srdf_filename)
    return path if Path(path).is_file() else None
