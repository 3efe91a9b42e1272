"""A close collision pair seen in its low-dimensional joint subspace qR (paper §III-A)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hybrid_collision.errors import InputError, RobotError
from hybrid_collision.jointspace.box import TWO_PI, JointBox
from hybrid_collision.robot import Robot
from hybrid_collision.validation import as_finite_array

#: A box side within this of 2π (rad) makes a revolute joint periodic; it is then set to exactly 2π.
PERIOD_TOLERANCE = 1e-6


def _names(value, what: str) -> list[str]:
    if isinstance(value, str):
        value = [value]
    try:
        names = [str(v) for v in value]
    except TypeError:
        raise InputError(f"{what} must be a list of names, got {type(value).__name__}") from None
    if not names:
        raise InputError(f"{what} is empty; give at least one name")
    if len(set(names)) != len(names):
        raise InputError(f"{what} lists a name twice: {names}")
    return names


@dataclass
class JointSpacePair:
    """Bodies A and B of a close pair, the joints qR they are checked in, sampling box, rest pose.

    ``bodies_a``/``bodies_b``: link names; a body is every collision geometry on its joint
    (``robot.body_geometry_ids``), a group is the union. ``joints``: the 2 or 3 joints of qR.
    ``box``: (k, 2) sampling ranges, default [-π, π) for each joint; a revolute joint whose
    range spans 2π is *periodic* (angles wrap). ``q_rest``: the actuated configuration used for
    every other joint: an (nq,) array (a full floating-base q is accepted too) or a dict
    {joint name: value} with zeros elsewhere; default zeros.
    """

    robot: Robot
    bodies_a: list[str]
    bodies_b: list[str]
    joints: list[str]
    box: np.ndarray | None = None
    q_rest: np.ndarray | None = None
    name: str | None = None
    joint_indices: np.ndarray = field(init=False, repr=False)
    periodic: np.ndarray = field(init=False, repr=False)
    geometry_ids_a: list[int] = field(init=False, repr=False)
    geometry_ids_b: list[int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        robot = self.robot
        if not isinstance(robot, Robot):
            raise InputError(f"robot must be a hybrid_collision.Robot (load_robot(...)), got {type(robot).__name__}")
        self.bodies_a = _names(self.bodies_a, "bodies_a")
        self.bodies_b = _names(self.bodies_b, "bodies_b")
        self.joints = _names(self.joints, "joints")
        k = len(self.joints)
        if k not in (2, 3):
            raise InputError(
                f"a joint-space pair needs 2 or 3 joints, got {k} ({self.joints}); "
                "use a capsule pair for other cases"
            )
        self.joint_indices = np.array([robot.joint_index(j) for j in self.joints], dtype=int)
        kinds = [robot.model.joints[robot.model.getJointId(j)].shortname() for j in self.joints]
        revolute = np.array([not kind.startswith("JointModelP") for kind in kinds])

        if self.box is None:
            box = np.tile([-math.pi, math.pi], (k, 1))
        else:
            box = as_finite_array(self.box, "box")
            if box.shape != (k, 2):
                raise InputError(
                    f"box must have shape ({k}, 2) — one [low, high] row per joint {self.joints} — got {box.shape}"
                )
            box = box.copy()
        span = box[:, 1] - box[:, 0]
        for j in range(k):
            if not span[j] > 0:
                raise InputError(f"box row {j} ({self.joints[j]}) must have low < high, got {box[j].tolist()}")
            if revolute[j] and span[j] > TWO_PI + PERIOD_TOLERANCE:
                raise InputError(
                    f"box row {j} ({self.joints[j]}) spans {span[j]:.6g} rad > 2π; a revolute joint "
                    "repeats after 2π, give a range of at most 2π"
                )
        self.periodic = revolute & (np.abs(span - TWO_PI) <= PERIOD_TOLERANCE)
        box[self.periodic, 1] = box[self.periodic, 0] + TWO_PI
        self.box = box

        if self.q_rest is None:
            self.q_rest = np.zeros(robot.nq)
        elif isinstance(self.q_rest, dict):
            q = np.zeros(robot.nq)
            for joint, value in self.q_rest.items():
                value = as_finite_array(value, f"q_rest[{joint!r}]")
                if value.shape != ():
                    raise InputError(f"q_rest[{joint!r}] must be one number, got shape {value.shape}")
                q[robot.joint_index(joint)] = float(value)
            self.q_rest = q
        else:
            self.q_rest = np.array(robot.actuated_q(self.q_rest, "q_rest"), dtype=float)
            if self.q_rest.shape != (robot.nq,):
                raise InputError(f"q_rest must be one configuration of {robot.nq} joints, got {self.q_rest.shape}")

        self.geometry_ids_a = sorted({g for b in self.bodies_a for g in robot.body_geometry_ids(b)})
        self.geometry_ids_b = sorted({g for b in self.bodies_b for g in robot.body_geometry_ids(b)})
        common = set(self.geometry_ids_a) & set(self.geometry_ids_b)
        if common:
            names = [robot.collision_model.geometryObjects[g].name for g in sorted(common)]
            raise RobotError(
                f"bodies_a {self.bodies_a} and bodies_b {self.bodies_b} share collision geometries {names} "
                "(bodies on the same joint); pick bodies on different joints"
            )
        if self.name is None:
            self.name = f"{'+'.join(self.bodies_a)}:{'+'.join(self.bodies_b)}"

    # ------------------------------------------------------------------ geometry of the box
    @property
    def k(self) -> int:
        """Dimension of qR."""
        return len(self.joints)

    @property
    def lower(self) -> np.ndarray:
        return self.box[:, 0]

    @property
    def upper(self) -> np.ndarray:
        return self.box[:, 1]

    @property
    def span(self) -> np.ndarray:
        return self.box[:, 1] - self.box[:, 0]

    def check_qr(self, qr, name: str = "qR") -> np.ndarray:
        """Validate a batch of subspace configurations, return it as (N, k) float64."""
        arr = as_finite_array(qr, name, self.k)
        return arr.reshape(-1, self.k)

    @property
    def joint_box(self) -> JointBox:
        """The sampling box (bounds + periodic sides) as a :class:`JointBox`."""
        return JointBox(lower=self.lower.copy(), upper=self.upper.copy(), periodic=self.periodic.copy())

    def wrap(self, qr) -> np.ndarray:
        """Periodic coordinates wrapped into [low, low + 2π); bounded ones unchanged."""
        return self.joint_box.wrap(qr)

    def difference(self, qa, qb) -> np.ndarray:
        """qa − qb, periodic coordinates along the shortest wrapped way, in [−π, π)."""
        return self.joint_box.difference(qa, qb)

    def full_q(self, qr: np.ndarray) -> np.ndarray:
        """(N, k) subspace configurations → (N, nq) actuated configurations around ``q_rest``."""
        qr = np.asarray(qr, dtype=float).reshape(-1, self.k)
        q = np.repeat(self.q_rest[None, :], qr.shape[0], axis=0)
        q[:, self.joint_indices] = qr
        return q

    def uniform(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` configurations uniform in the box (periodic sides half-open)."""
        return self.joint_box.uniform(n, rng)

    def describe(self) -> dict:
        """Plain JSON-able description (also what worker processes rebuild the pair from)."""
        return {
            "robot": self.robot.name,
            "source": dict(self.robot.source),
            "pair": self.name,
            "bodies_a": list(self.bodies_a),
            "bodies_b": list(self.bodies_b),
            "joints": list(self.joints),
            "box": self.box.tolist(),
            "periodic": [bool(p) for p in self.periodic],
            "q_rest": self.q_rest.tolist(),
        }
