"""Symbolic forward kinematics and frame Jacobians (CasADi SX) built from a ``pinocchio.Model``.

The ``pin`` wheel ships no ``pinocchio.casadi``, so the joint tree is walked here: every joint
placement ``oMi[j] = oMi[parent] * jointPlacement[j] * M_j(q)`` and frame placement
``oMf = oMi[parentJoint] * frame.placement`` becomes a CasADi SX expression. Placements are built
lazily and cached, so the kinematic prefix shared by several frames exists once in the graph.

Jacobians are analytic (not AD): in the LOCAL_WORLD_ALIGNED convention column ``j`` of a frame's
6×n Jacobian is ``[a_j × (p_frame − o_j); a_j]`` for a revolute joint and ``[a_j; 0]`` for a
prismatic one (``a_j`` the joint axis in world axes, ``o_j`` the joint origin), zero for joints
not on the frame's path to the root. Zero columns are *structural* zeros, so generated code never
touches them. These are the frame Jacobians ``J_t``, ``J_R`` of the paper's eq. 2–3.

A mimic joint (Pinocchio's ``JointModelMimic``, no coordinate of its own) moves by
``scale · q[leader] + offset``; its column is added, times ``scale``, to its leader's.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from hybrid_collision.errors import RobotError

_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


@dataclass(frozen=True)
class JointAxis:
    """A 1-DoF joint's motion: ``kind`` ("revolute" | "prismatic"), unit ``axis`` in the joint frame,
    and the joint's index in ``q`` (= its index in ``v``). The joint's value is
    ``scale · q[index] + offset``: ``scale`` 1 and ``offset`` 0 except for a mimic joint, whose
    ``index`` is its leader's (``mimic`` True)."""

    kind: str
    axis: np.ndarray
    index: int
    scale: float = 1.0
    offset: float = 0.0
    mimic: bool = False


#: Follower value at which a mimic joint's motion is probed (rad or m).
_PROBE = 0.5


def _mimic_axis(model: pin.Model, joint_id: int) -> JointAxis:
    """The motion of a mimic joint, read from Pinocchio's own kinematics (the Python bindings do not
    expose the joint it wraps): its placement relative to its parent with the follower at 0 and at
    ``_PROBE`` gives a pure rotation (revolute) or a pure translation (prismatic)."""
    joint, name = model.joints[joint_id], model.names[joint_id]
    mimic = joint.extract()
    scale, offset = float(mimic.scaling), float(mimic.offset)
    index = int(joint.idx_q)
    if scale == 0.0 or not (np.isfinite(scale) and np.isfinite(offset)):
        raise RobotError(f"mimic joint {name!r} has multiplier {scale} and offset {offset}: give a finite, non-zero "
                         "multiplier in the URDF")
    data = model.createData()
    motion = []
    for value in (0.0, _PROBE):
        q = pin.neutral(model)
        q[index] = (value - offset) / scale
        pin.forwardKinematics(model, data, q)
        motion.append(model.jointPlacements[joint_id].inverse() * data.liMi[joint_id])
    rest, moved = motion
    rot, trans = moved.rotation, moved.translation
    if not (np.allclose(rest.rotation, np.eye(3), atol=1e-9) and np.allclose(rest.translation, 0.0, atol=1e-9)):
        raise RobotError(f"mimic joint {name!r}: its motion at value 0 is not the identity; only revolute and "
                         "prismatic joints can be mimicked")
    if np.allclose(rot, np.eye(3), atol=1e-12):
        kind, axis = "prismatic", np.asarray(trans, dtype=float) / _PROBE
    elif np.allclose(trans, 0.0, atol=1e-12):
        kind, axis = "revolute", np.asarray(pin.log3(rot), dtype=float).ravel() / _PROBE
    else:
        raise RobotError(f"mimic joint {name!r} both rotates and translates: only revolute and prismatic joints "
                         "can be mimicked")
    return JointAxis(kind=kind, axis=_snap(axis, 1e-12), index=index, scale=scale, offset=offset, mimic=True)


def joint_axis(model: pin.Model, joint_id: int) -> JointAxis:
    """Read the motion axis of joint ``joint_id``; :class:`RobotError` for unsupported joint types."""
    joint = model.joints[joint_id]
    short = joint.shortname()
    name = model.names[joint_id]
    if short == "JointModelMimic":
        return _mimic_axis(model, joint_id)
    kinds = {"JointModelR": "revolute", "JointModelP": "prismatic"}
    kind = axis = None
    for stem, k in kinds.items():
        letter = short[len(stem):]
        if short.startswith(stem) and letter in _AXES:
            kind, axis = k, _AXES[letter].copy()
    if short == "JointModelRevoluteUnaligned":
        kind, axis = "revolute", np.array(joint.extract().axis, dtype=float).ravel()
    elif short == "JointModelPrismaticUnaligned":
        kind, axis = "prismatic", np.array(joint.extract().axis, dtype=float).ravel()
    if kind is None:
        raise RobotError(
            f"joint {name!r} (id {joint_id}) is a {short}: symbolic kinematics supports only revolute "
            "(RX/RY/RZ/RevoluteUnaligned) and prismatic (PX/PY/PZ/PrismaticUnaligned) joints and mimic "
            "joints of those. Load the robot with hybrid_collision.load_robot (a continuous joint becomes a "
            "revolute joint of angle q), lock it (fixed joint in the URDF or pinocchio.buildReducedModel) or "
            "replace it."
        )
    if joint.nq != 1 or joint.nv != 1 or joint.idx_q != joint.idx_v:
        raise RobotError(f"joint {name!r} ({short}) must have nq = nv = 1 with idx_q == idx_v")
    norm = float(np.linalg.norm(axis))
    if not np.isfinite(norm) or abs(norm - 1.0) > 1e-9:
        raise RobotError(f"joint {name!r} has a non-unit axis {axis.tolist()}; fix the URDF axis")
    return JointAxis(kind=kind, axis=axis, index=int(joint.idx_q))


def _snap(values: np.ndarray, tol: float) -> np.ndarray:
    """Round entries within ``tol`` of 0 or ±1 to exactly 0 / ±1 (URDF round-off), so that the SX
    graph simplifies multiplications by them away."""
    out = np.array(values, dtype=float)
    if tol > 0:
        for target in (0.0, 1.0, -1.0):
            out[np.abs(out - target) <= tol] = target
    return out


def _const(values: np.ndarray) -> ca.SX:
    """Numeric matrix as SX with structural zeros."""
    return ca.sparsify(ca.SX(ca.DM(np.atleast_2d(values) if values.ndim == 1 else values)))


def _compose(r_a: ca.SX, p_a: ca.SX, r_b: ca.SX, p_b: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(R_a, p_a) * (R_b, p_b) = (R_a R_b, R_a p_b + p_a)``."""
    return ca.sparsify(ca.mtimes(r_a, r_b)), ca.sparsify(ca.mtimes(r_a, p_b) + p_a)


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.sparsify(
        ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    )


def _rotation(axis: np.ndarray, c: ca.SX, s: ca.SX) -> ca.SX:
    """Rotation by the angle with cosine ``c``, sine ``s`` about the unit ``axis`` (Rodrigues:
    ``c I + s [a]x + (1 − c) a aᵀ``); exact 0/1 entries for the coordinate axes."""
    ax, ay, az = (float(v) for v in axis)
    r = ca.SX(3, 3)
    if (ax, ay, az) == (1.0, 0.0, 0.0):
        r[0, 0] = 1
        r[1, 1], r[1, 2], r[2, 1], r[2, 2] = c, -s, s, c
    elif (ax, ay, az) == (0.0, 1.0, 0.0):
        r[1, 1] = 1
        r[0, 0], r[0, 2], r[2, 0], r[2, 2] = c, s, -s, c
    elif (ax, ay, az) == (0.0, 0.0, 1.0):
        r[2, 2] = 1
        r[0, 0], r[0, 1], r[1, 0], r[1, 1] = c, -s, s, c
    else:
        one_c = 1 - c
        a = (ax, ay, az)
        skew = ((0.0, -az, ay), (az, 0.0, -ax), (-ay, ax, 0.0))
        for i in range(3):
            for k in range(3):
                r[i, k] = (c if i == k else 0) + s * skew[i][k] + one_c * (a[i] * a[k])
        r = ca.sparsify(r)
    return r


class SymbolicKinematics:
    """Symbolic placements and LOCAL_WORLD_ALIGNED Jacobians of a Pinocchio model's joints and frames.

    ``q`` is the configuration expression the kinematics is built on (default: a fresh
    ``SX.sym("q", nq)``); pass any SX (nq × 1) expression to build on something else.
    Entries of the constant placements within ``snap`` of 0 or ±1 are rounded to exactly 0 / ±1.

    >>> kin = SymbolicKinematics(hc.load_robot("solo12").model)
    >>> R, p = kin.frame_placement("FL_FOOT")
    >>> J = kin.frame_jacobian_world_aligned("FL_FOOT")      # SX 6 × 12, 3 structural columns
    """

    def __init__(self, model: pin.Model, q: ca.SX | None = None, *, snap: float = 1e-15) -> None:
        self.axes: dict[int, JointAxis] = {j: joint_axis(model, j) for j in range(1, model.njoints)}
        own = sorted(a.index for a in self.axes.values() if not a.mimic)
        if model.nq != model.nv or own != list(range(model.nq)):
            raise RobotError(f"model has nq = {model.nq}, nv = {model.nv}: expected one q per joint")
        self.model = model
        self.nq = int(model.nq)
        self.snap = float(snap)
        if q is None:
            q = ca.SX.sym("q", self.nq)
        q = ca.SX(q)
        if q.shape != (self.nq, 1):
            raise RobotError(f"q must be an SX of shape ({self.nq}, 1), got {q.shape}")
        self.q = q
        self._joint: dict[int, tuple[ca.SX, ca.SX]] = {0: (ca.SX.eye(3), ca.SX(3, 1))}
        self._frame: dict[int, tuple[ca.SX, ca.SX]] = {}
        self._axis_world: dict[int, ca.SX] = {}
        self._jacobian: dict[int, ca.SX] = {}
        self._trig: dict[tuple[int, float, float], tuple[ca.SX, ca.SX]] = {}

    # -- ids ---------------------------------------------------------------------------------
    def frame_id(self, frame: int | str) -> int:
        """Frame id from a name or an id (validated)."""
        if isinstance(frame, str):
            if not self.model.existFrame(frame):
                raise RobotError(f"the model has no frame {frame!r}; see [f.name for f in model.frames]")
            return int(self.model.getFrameId(frame))
        fid = int(frame)
        if not 0 <= fid < self.model.nframes:
            raise RobotError(f"frame id {fid} out of range [0, {self.model.nframes})")
        return fid

    def support(self, joint_id: int) -> list[int]:
        """Joints from the root to ``joint_id`` (inclusive), universe excluded."""
        chain = []
        j = int(joint_id)
        while j > 0:
            chain.append(j)
            j = int(self.model.parents[j])
        return chain[::-1]

    # -- placements --------------------------------------------------------------------------
    def _constant_placement(self, placement: pin.SE3) -> tuple[ca.SX, ca.SX]:
        r = _snap(placement.rotation, self.snap)
        p = _snap(placement.translation, self.snap)
        return _const(r), ca.sparsify(ca.SX(ca.DM(p.reshape(3, 1))))

    def joint_value(self, joint_id: int) -> ca.SX:
        """The joint's angle or displacement: ``q[index]``, or ``scale · q[leader] + offset`` (mimic)."""
        ax = self.axes[int(joint_id)]
        value = self.q[ax.index]
        return value * ax.scale + ax.offset if ax.mimic else value

    def _cos_sin(self, joint_id: int) -> tuple[ca.SX, ca.SX]:
        ax = self.axes[int(joint_id)]
        key = (ax.index, ax.scale, ax.offset)
        if key not in self._trig:
            qi = self.joint_value(joint_id)
            self._trig[key] = (ca.cos(qi), ca.sin(qi))
        return self._trig[key]

    def add_column(self, jac: ca.SX, joint_id: int, column) -> None:
        """Add a joint's velocity column to ``jac`` (in place): at its own index, or times ``scale``
        at its leader's (mimic; a leader and its followers on one path add up)."""
        ax = self.axes[int(joint_id)]
        col = column * ax.scale if ax.mimic else column
        if ax.mimic or jac[:, ax.index].nnz():
            jac[:, ax.index] = jac[:, ax.index] + col
        else:
            jac[:, ax.index] = col

    def joint_placement(self, joint_id: int) -> tuple[ca.SX, ca.SX]:
        """World placement ``oMi`` of joint ``joint_id``: rotation (3×3) and translation (3×1)."""
        joint_id = int(joint_id)
        if joint_id in self._joint:
            return self._joint[joint_id]
        if not 0 < joint_id < self.model.njoints:
            raise RobotError(f"joint id {joint_id} out of range [0, {self.model.njoints})")
        r_par, p_par = self.joint_placement(int(self.model.parents[joint_id]))
        r_pl, p_pl = self._constant_placement(self.model.jointPlacements[joint_id])
        r_a, p_a = _compose(r_par, p_par, r_pl, p_pl)
        ax = self.axes[joint_id]
        if ax.kind == "revolute":
            c, s = self._cos_sin(joint_id)
            r = ca.sparsify(ca.mtimes(r_a, _rotation(ax.axis, c, s)))
            p = p_a
        else:
            r = r_a
            p = ca.sparsify(p_a + ca.mtimes(r_a, _const(ax.axis.reshape(3, 1))) * self.joint_value(joint_id))
        self._joint[joint_id] = (r, p)
        return r, p

    def frame_placement(self, frame: int | str) -> tuple[ca.SX, ca.SX]:
        """World placement ``oMf`` of a frame (id or name): rotation (3×3) and translation (3×1)."""
        fid = self.frame_id(frame)
        if fid not in self._frame:
            f = self.model.frames[fid]
            r_j, p_j = self.joint_placement(int(f.parentJoint))
            pl = f.placement
            if np.array_equal(pl.rotation, np.eye(3)) and not np.any(pl.translation):
                self._frame[fid] = (r_j, p_j)
            else:
                self._frame[fid] = _compose(r_j, p_j, *self._constant_placement(pl))
        return self._frame[fid]

    def joint_axis_world(self, joint_id: int) -> ca.SX:
        """Unit motion axis of a joint in world axes (3×1)."""
        joint_id = int(joint_id)
        if joint_id not in self._axis_world:
            r, _ = self.joint_placement(joint_id)
            self._axis_world[joint_id] = ca.sparsify(
                ca.mtimes(r, _const(self.axes[joint_id].axis.reshape(3, 1)))
            )
        return self._axis_world[joint_id]

    # -- Jacobians ---------------------------------------------------------------------------
    def point_jacobian(self, joint_id: int, point: ca.SX) -> ca.SX:
        """Linear-velocity Jacobian (3×n, world axes) of a point rigidly attached to joint
        ``joint_id``, given its world position ``point`` (3×1 SX): column j is ``a_j × (p − o_j)``
        (revolute) or ``a_j`` (prismatic) for the joints on the path, structurally zero elsewhere."""
        point = ca.SX(point)
        jac = ca.SX(3, self.nq)
        for j in self.support(joint_id):
            a = self.joint_axis_world(j)
            if self.axes[j].kind == "revolute":
                self.add_column(jac, j, _cross(a, point - self.joint_placement(j)[1]))
            else:
                self.add_column(jac, j, a)
        return ca.sparsify(jac)

    def frame_jacobian_world_aligned(self, frame: int | str) -> ca.SX:
        """The 6×n frame Jacobian in pinocchio's LOCAL_WORLD_ALIGNED convention: rows 0:3 the
        linear velocity of the frame origin, rows 3:6 the angular velocity, both in world axes."""
        fid = self.frame_id(frame)
        if fid not in self._jacobian:
            joint = int(self.model.frames[fid].parentJoint)
            _, p = self.frame_placement(fid)
            jac = ca.SX(6, self.nq)
            jac[0:3, :] = self.point_jacobian(joint, p)
            angular = ca.SX(3, self.nq)
            for j in self.support(joint):
                if self.axes[j].kind == "revolute":
                    self.add_column(angular, j, self.joint_axis_world(j))
            jac[3:6, :] = angular
            self._jacobian[fid] = ca.sparsify(jac)
        return self._jacobian[fid]

    # -- convenience -------------------------------------------------------------------------
    def frames_function(self, frames, *, name: str = "frames", jacobians: bool = True) -> ca.Function:
        """A ``casadi.Function`` q → (R_0, p_0, [J_0,] R_1, p_1, ...) for the given frames
        (needs ``q`` to be a pure symbol)."""
        outs, names = [], []
        for k, frame in enumerate(frames):
            r, p = self.frame_placement(frame)
            outs += [r, p]
            names += [f"R{k}", f"p{k}"]
            if jacobians:
                outs.append(self.frame_jacobian_world_aligned(frame))
                names.append(f"J{k}")
        return ca.Function(name, [self.q], outs, ["q"], names)
