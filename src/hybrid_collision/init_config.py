"""``hybrid-collision init``: a first collision config (TOML) for any robot, found by sampling.

Candidate pairs are every two *bodies* (a body = every collision geometry rigidly attached to one
joint, named by its first link) that are not on the same joint, not parent and child (one joint
between them) and not marked ``Adjacent`` by the SRDF (only "Adjacent" entries are trusted: "Never"
and "Default" come from the SRDF author's own sampling, which the meshes can disprove). Each
candidate is checked on ``samples`` random configurations within the joint limits (seeded): first
with the fitted capsules (they contain every mesh vertex, so capsules apart ⇒ meshes apart), then,
only where the capsules touch, with coal's exact mesh collision. A body whose single capsule
wastes room gets up to ``max_capsules`` (``fit_body_capsules``: one more where it saves at least
``min_saving`` of the union's volume; ``[capsules.<link>] count = k`` in the config); a pair's
capsule distance is then the minimum over its capsule pairs (the union's).

Contacts rarer than the sampling: for a pair that never collided but whose capsules came within
``SEARCH_GAP``, a descent on coal's exact mesh distance over the joints between the bodies, from
the samples where the capsules came closest, looks for a colliding configuration.

A pair whose meshes collide somewhere becomes

* a **joint-space pair** when 2 or 3 joints lie on the kinematic-tree path between its bodies
  (their relative placement depends on those joints only) and its capsules would lose much of that
  range of motion: the capsules collide in at least ``lost_range_threshold`` of the sampled
  configurations where the meshes are free (by default :data:`LOST_RANGE_THRESHOLDS`, by the
  number of joints);
* a **capsule pair** otherwise.

Pairs that never collide in the samples (or collide in every one) go to ``skipped`` with the reason.

A joint-space pair whose exact mesh labels agree, on the sampled configurations, with an earlier
pair's under a sign flip s of its joints (label(P2, q) = label(P1, s·q), the boxes mapped onto each
other by s) reuses that pair's network (``mirror_of``, ``mirror_signs``): left and right legs. The
joints of the two pairs are matched by their place on the kinematic-tree path between the bodies,
never by their names; the tolerances are the ``MIRROR_*`` constants.
"""

from __future__ import annotations

import hashlib
import math
import os
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from hybrid_collision.errors import InputError, RobotError
from hybrid_collision.files import atomic_write_text
from hybrid_collision.parallel import map_ordered, scheduler_address
from hybrid_collision.robot import joints_on_path, load_robot_from_source, srdf_adjacent_links
from hybrid_collision.validation import positive_int

__all__ = ["InitResult", "init_config", "DEFAULT_SAMPLES", "LOST_RANGE_THRESHOLDS", "INIT_MAX_CAPSULES",
           "INIT_MIN_SAVING"]

#: Random configurations checked by default (a few seconds on Solo12).
DEFAULT_SAMPLES = 3000
#: A pair with 1, 2 or 3 joints between its bodies becomes a joint-space pair when its capsules collide
#: in at least this share of the sampled configurations where its meshes are free: a few times what
#: its distance loses at init's sizes, so a learned pair is chosen where it saves range (1 joint: the
#: exact interval distance, < 1 %; 2 joints: 0.3–2 % of the grid on solo12, panda, go1 and g1; 3
#: joints: 1.5–2.4 % on Solo12's base vs lower legs, whose capsules lose 7–13 %, with
#: :data:`HIDDEN` and :data:`INIT_TRAINING`; benchmarks/robot_coverage.md).
LOST_RANGE_THRESHOLDS = {1: 0.03, 2: 0.03, 3: 0.05}
#: Capsules per body ``init`` may fit (``fit_body_capsules``): a pair of bodies with k_A and k_B
#: capsules is k_A·k_B rows of the model.
INIT_MAX_CAPSULES = 3
#: Share of the union's volume one more capsule must save (``fit_body_capsules``' ``min_saving``).
#: Lower than the library's default (0.23, the gap in the savings' distribution): what counts here
#: is the share of free configurations that capsule rows call colliding, and with 0.05 it drops on
#: each of panda, go1, g1 and talos (by 1.2–5.4 points of the free configurations, on two seeds) at
#: the price of 2–5 times as many capsule rows; 0.10 gains half of that or less.
INIT_MIN_SAVING = 0.05

#: Joint-space sampling sizes init writes, by the number of joints. One joint: the exact interval
#: distance needs only the intervals' ends. Two joints: the built-in configs' sizes (about a minute
#: of training per network on 2 cores; the grid lost range of panda's link5–link7 pair fell from
#: 2.4 % at 5000 / 1000 / 60 with short training to 0.9 %). Three joints: sizes that keep a build
#: within minutes (Solo12's base vs lower legs lose 3.9–4.4 % of their grid at 30 000 / 6 000 / 30,
#: 8.7 % at 10 000 / 2 000 / 24; the whole Solo12 build 499 s against 297 s, benchmarks/robot_coverage.md);
#: :data:`PRODUCTION_SIZES` is what to raise them to for a production model.
INIT_SIZES = {1: {"n_random": 2000, "n_surface": 200, "grid": 2000},
              2: {"n_random": 20000, "n_surface": 4000, "grid": 200},
              3: {"n_random": 30000, "n_surface": 6000, "grid": 30}}
PRODUCTION_SIZES = {2: {"n_random": 20000, "n_surface": 4000, "grid": 200},
                    3: {"n_random": 100000, "n_surface": 20000, "grid": 60}}
#: Hidden widths init writes by the number of joints.
HIDDEN = {2: [20], 3: [24, 12]}
#: Training options init writes by the number of joints, measured on Solo12 at init's sizes (grid
#: lost range, 0 grid false negatives each). Two joints: the notch recipe (Table I's [4,20,1] row):
#: the FL shoulder loses 0.43 / 0.33 / 0.38 % of its 200² grid (seeds 0 / 1 / 2) against 0.98 % for
#: a [4,8,1] with the default tuning and 0.70 % for a [4,20,1], for about 2.5 times the [4,8,1]'s
#: training time; a [4,8,1] is too small for it (2.1 %). Three joints: the wide-band recipe with
#: a shorter fit and tuning than the defaults (max_iter 3000, tune_iter 2000; most of a 3-D build is
#: its calibration anyway): base vs FL lower leg loses 1.53 % of its 30³ grid with [6,24,12,1],
#: 2.49 % with [6,32,1], 3.12 % with [6,18,1] (3.39 % without the recipe, 3.74 % with notch), for
#: about the same training time.
INIT_TRAINING = {2: 'recipe = "notch"', 3: 'recipe = "wide-band", max_iter = 2000, tune_iter = 1000'}


@dataclass
class _Body:
    name: str  # the link naming the body (the first link with a collision geometry on the joint)
    joint: int  # Pinocchio joint id (0 = the fixed base)
    links: list[str]  # every link (BODY frame) on the joint
    geometry_ids: list[int]


@dataclass
class InitResult:
    """What :func:`init_config` found and wrote.

    ``capsule_pairs``: ``{a, b, reason, ...}``; ``joint_space_pairs``: ``{bodies_a, bodies_b, joints,
    reason, ...}``; ``skipped``: ``{a, b, reason}`` (the ``init --json`` keys). ``text``: the TOML.
    """

    path: str | None
    robot: str
    text: str
    capsule_pairs: list[dict] = field(default_factory=list)
    joint_space_pairs: list[dict] = field(default_factory=list)
    skipped: list[dict] = field(default_factory=list)
    samples: int = 0
    seed: int = 0
    seconds: float = 0.0
    exact_checks: int = 0
    mirror_seconds: float = 0.0  # spent looking for mirrored joint-space pairs
    #: bodies of the capsule pairs with several capsules → {count, volume_saved_pct}
    capsule_counts: dict = field(default_factory=dict)
    q: np.ndarray | None = field(default=None, repr=False)  # (samples, n) the sampled configurations
    mesh_collision: dict = field(default_factory=dict, repr=False)  # candidate pair → (samples,) bool

    def as_dict(self) -> dict:
        return {
            "path": self.path,
            "robot": self.robot,
            "capsule_pairs": self.capsule_pairs,
            "joint_space_pairs": self.joint_space_pairs,
            "skipped": self.skipped,
            "samples": self.samples,
            "seed": self.seed,
            "seconds": self.seconds,
            "exact_checks": self.exact_checks,
            "mirror_seconds": self.mirror_seconds,
            "capsule_counts": self.capsule_counts,
        }


# ----------------------------------------------------------------------------------------------
# robot structure


def _bodies(robot) -> list[_Body]:
    """One body per joint carrying collision geometry, in joint order."""
    model, geom = robot.model, robot.collision_model
    by_joint: dict[int, list[int]] = {}
    for gid, obj in enumerate(geom.geometryObjects):
        by_joint.setdefault(int(obj.parentJoint), []).append(gid)
    bodies = []
    for joint in sorted(by_joint):
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint]
        parent_frames = sorted({int(geom.geometryObjects[g].parentFrame) for g in by_joint[joint]})
        named = [model.frames[i].name for i in parent_frames
                 if i < len(model.frames) and model.frames[i].type == pin.FrameType.BODY
                 and model.frames[i].parentJoint == joint]
        if not links:
            raise RobotError(f"robot {robot.name!r}: joint {model.names[joint]!r} carries collision geometry "
                             "but no link (BODY frame); check the URDF")
        bodies.append(_Body(name=(named or links)[0], joint=joint, links=links, geometry_ids=by_joint[joint]))
    return bodies


def _srdf_path_of(name: str) -> str | None:
    """The SRDF of an example-robot-data robot, located without loading it again."""
    try:
        import example_robot_data as erd
        from example_robot_data.robots_loader import getModelPath

        cls = erd.robots_loader.ROBOTS.get(name)
        if cls is None or not getattr(cls, "srdf_filename", ""):
            return None
        urdf_rel = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        base = cls.model_path or getModelPath(urdf_rel)
        path = os.path.join(base, cls.path, cls.srdf_subpath, cls.srdf_filename)
        return path if os.path.isfile(path) else None
    except Exception:  # noqa: BLE001 - an SRDF we cannot find only means no Adjacent entries
        return None


def _sampling_ranges(robot) -> np.ndarray:
    """(n, 2) ranges to sample each joint of q in: its limits, a revolute range wider than 2π cut to
    [-π, π] (the same configurations; a continuous joint's limits are [-π, π]). Mimic joints have
    no coordinate (they follow their leader)."""
    lo, hi = robot.lower_limits, robot.upper_limits
    out = np.empty((robot.nq, 2))
    for j in range(1, robot.model.njoints):
        if robot.model.joints[j].nq == 0:
            continue
        idx = robot.model.joints[j].idx_q
        kind = robot.model.joints[j].shortname()
        revolute = not kind.startswith("JointModelP")
        a, b = float(lo[idx]), float(hi[idx])
        if revolute and (not (math.isfinite(a) and math.isfinite(b)) or b - a >= 2 * math.pi):
            a, b = -math.pi, math.pi
        if not (math.isfinite(a) and math.isfinite(b)) or b < a:
            raise RobotError(f"joint {robot.model.names[j]!r} of robot {robot.name!r} has no finite limits "
                             f"([{a}, {b}]); give it limits in the URDF")
        out[idx] = (a, b)
    return out


# ----------------------------------------------------------------------------------------------
# sampling


def _progress_bar(total: int, progress: bool | None):
    from hybrid_collision.logs import progress_bar

    return progress_bar(progress, "init: sampling", total=total, unit="cfg")


class _Sampler:
    """Capsule bound and exact mesh collision of the candidate pairs at many configurations.

    ``capsules``: body name → its capsules (a list; their union contains every mesh vertex of the
    body). A pair's capsule distance is the minimum over its capsule pairs: the distance between
    the two unions, still ≤ the mesh distance."""

    def __init__(self, robot, bodies: list[_Body], capsules: dict, pairs: list[tuple[int, int]]):
        import coal

        self.coal = coal
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.geom = robot.collision_model
        self.geom_data = pin.GeometryData(self.geom)
        self.objects = self.geom.geometryObjects
        # one row per capsule of every body that has capsules; `first[i]` its capsules' rows
        carrier = sorted({k for pair in pairs for k in pair})
        self.frame_ids = [robot.body_frame_id(bodies[k].name) for k in carrier]
        owner, caps, first = [], [], {}
        for slot, k in enumerate(carrier):
            first[k] = list(range(len(caps), len(caps) + len(capsules[bodies[k].name])))
            caps += list(capsules[bodies[k].name])
            owner += [slot] * len(capsules[bodies[k].name])
        self.owner = np.array(owner, dtype=int)
        self.caps_a = np.array([c.a for c in caps]).reshape(-1, 3)
        self.caps_b = np.array([c.b for c in caps]).reshape(-1, 3)
        self.radii = np.array([c.radius for c in caps])
        # the capsule pairs of every body pair, grouped by body pair (reduceat takes each group's min)
        rows = [(ca, cb) for i, j in pairs for ca in first[i] for cb in first[j]]
        self.ca = np.array([r[0] for r in rows], dtype=int)
        self.cb = np.array([r[1] for r in rows], dtype=int)
        self.group_start = np.cumsum([0] + [len(first[i]) * len(first[j]) for i, j in pairs])[:-1]
        self.pairs = list(pairs)
        self.geometry_pairs = [[(ga, gb) for ga in bodies[i].geometry_ids for gb in bodies[j].geometry_ids]
                               for i, j in pairs]
        self.request = coal.CollisionRequest()
        self.exact_checks = 0
        self.distance_checks = 0

    def capsule_distances(self, q: np.ndarray) -> np.ndarray:
        """(N, P) signed distances between the pairs' capsule unions (≤ the mesh distances)."""
        from hybrid_collision.capsules.segment import capsule_distance

        n, nb = q.shape[0], len(self.frame_ids)
        if not len(self.pairs):
            return np.zeros((n, 0))
        rot = np.empty((n, nb, 3, 3))
        trans = np.empty((n, nb, 3))
        for s in range(n):
            pin.forwardKinematics(self.model, self.data, q[s])
            for k, f in enumerate(self.frame_ids):
                m = pin.updateFramePlacement(self.model, self.data, f)
                rot[s, k] = m.rotation
                trans[s, k] = m.translation
        rot, trans = rot[:, self.owner], trans[:, self.owner]
        wa = np.einsum("nbij,bj->nbi", rot, self.caps_a) + trans
        wb = np.einsum("nbij,bj->nbi", rot, self.caps_b) + trans
        ca, cb = self.ca, self.cb
        d = capsule_distance(wa[:, ca], wb[:, ca], self.radii[ca], wa[:, cb], wb[:, cb], self.radii[cb]).distance
        return np.minimum.reduceat(d, self.group_start, axis=1)

    def mesh_collisions(self, q: np.ndarray, flags: np.ndarray, bar=None) -> np.ndarray:
        """(N, P) bool: coal's exact mesh collision, checked only where ``flags`` (N, P) is set."""
        coal = self.coal
        out = np.zeros(flags.shape, dtype=bool)
        for s in range(q.shape[0]):
            ks = np.flatnonzero(flags[s])
            if ks.size:
                pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data, q[s])
                placements: dict[int, object] = {}
                for k in ks:
                    for ga, gb in self.geometry_pairs[k]:
                        for g in (ga, gb):
                            if g not in placements:
                                m = self.geom_data.oMg[g]
                                placements[g] = coal.Transform3s(m.rotation, m.translation)
                        self.exact_checks += 1
                        result = coal.CollisionResult()
                        if coal.collide(self.objects[ga].geometry, placements[ga], self.objects[gb].geometry,
                                        placements[gb], self.request, result):
                            out[s, k] = True
                            break
            if bar is not None:
                bar.update(1)
        return out

    def mesh_distance(self, q: np.ndarray, k: int, dofs: list[int]) -> tuple[float, np.ndarray]:
        """Coal's exact distance between pair ``k``'s meshes at one configuration (the closest of
        its geometry pairs) and its gradient in the coordinates ``dofs`` (from the witness points:
        ∂d/∂q = n · (J_b(p_b) − J_a(p_a)), n the unit normal from a to b). For meshes that overlap,
        coal's distance is ≤ 0 and the gradient is not meaningful."""
        coal = self.coal
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateGeometryPlacements(model, data, self.geom, self.geom_data, q)
        best = (math.inf, None, None, None, None)
        for ga, gb in self.geometry_pairs[k]:
            ma, mb = self.geom_data.oMg[ga], self.geom_data.oMg[gb]
            result = coal.DistanceResult()
            self.distance_checks += 1
            d = coal.distance(self.objects[ga].geometry, coal.Transform3s(ma.rotation, ma.translation),
                              self.objects[gb].geometry, coal.Transform3s(mb.rotation, mb.translation),
                              coal.DistanceRequest(), result)
            if d < best[0]:
                best = (d, ga, gb, np.array(result.getNearestPoint1()), np.array(result.getNearestPoint2()))
        d, ga, gb, pa, pb = best
        if not d > 0:
            return float(d), np.zeros(len(dofs))
        normal = (pb - pa) / max(np.linalg.norm(pb - pa), 1e-12)

        def point_jacobian(joint: int, p: np.ndarray) -> np.ndarray:
            jac = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.WORLD)[:, dofs]
            return jac[:3] - np.cross(p, jac[3:].T).T  # v_p = v_O + ω × p (WORLD: v_O at the origin)

        grad = normal @ (point_jacobian(int(self.objects[gb].parentJoint), pb)
                         - point_jacobian(int(self.objects[ga].parentJoint), pa))
        return float(d), grad


#: Sampled configurations per task when the exact labelling runs on a Dask cluster.
CLUSTER_CHUNK = 256
# A worker keeps one sampler per init run and thread (a Dask worker may run tasks in threads).
_WORKER_SAMPLERS = threading.local()


def _label_chunk(key: str, source: dict, bodies: list[_Body], capsules: dict, pairs: list[tuple[int, int]],
                 q: np.ndarray, flags: np.ndarray) -> tuple[np.ndarray, int]:
    """:meth:`_Sampler.mesh_collisions` of one chunk on a cluster worker, with its exact-check count;
    the worker rebuilds the robot from its ``source`` once per run."""
    cache = _WORKER_SAMPLERS.__dict__
    sampler = cache.get(key)
    if sampler is None:
        cache.clear()  # an earlier run's sampler is not needed again
        sampler = cache[key] = _Sampler(load_robot_from_source(source), bodies, capsules, pairs)
    before = sampler.exact_checks
    labels = sampler.mesh_collisions(q, flags)
    return labels, sampler.exact_checks - before


def _mesh_collisions(sampler: _Sampler, robot, bodies: list[_Body], capsules: dict, q: np.ndarray,
                     flags: np.ndarray, bar, address: str | None) -> np.ndarray:
    """The exact labels of the flagged samples: here, or in chunks on the Dask scheduler ``address``
    (the same labels: each is coal's answer at one configuration)."""
    if address is None:
        return sampler.mesh_collisions(q, flags, bar)
    if not robot.source:
        raise InputError("init on a Dask scheduler needs a robot loaded by name or from a URDF (its source "
                         "is sent to the workers); this Robot has none: run it locally (scheduler='local')")
    key = uuid.uuid4().hex
    starts = range(0, len(q), CLUSTER_CHUNK)
    items = [(key, dict(robot.source), bodies, capsules, sampler.pairs, q[i:i + CLUSTER_CHUNK],
              flags[i:i + CLUSTER_CHUNK]) for i in starts]
    out = []
    for labels, checks in map_ordered(_label_chunk, items, scheduler=address):
        out.append(labels)
        sampler.exact_checks += checks
        bar.update(len(labels))
    return np.concatenate(out) if out else np.zeros(flags.shape, dtype=bool)


def _capsule_distances(sampler: _Sampler, q: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """(N, P) capsule-union distances of the sampler's pairs at ``q``, ``chunk`` samples at a time."""
    return np.concatenate([sampler.capsule_distances(q[i:i + chunk]) for i in range(0, len(q), chunk)])


#: The local search starts from samples where a pair's capsules are closer than this (m). Wide: a
#: contact rarer than the sampling may lie far from every sample (a Talos foot and arm: capsules
#: ≥ 8 cm apart in 3000 samples, in contact in 1 of 3000 others); the descent covers the distance.
SEARCH_GAP = 0.15

#: Capsules closer than this (m) count as touching (round-off; they contain the meshes).
_TOUCH = 1e-9


#: The local search descends from this many samples, those where the pair's capsules came closest, ...
SEARCH_STARTS = 8
#: ... at most this many steps each, ...
SEARCH_STEPS = 25
#: ... each a Gauss-Newton step on the exact mesh distance aimed this far (m) past contact, no
#: coordinate moving more than this share of its range in one step.
SEARCH_OVERSHOOT = 2e-3
SEARCH_MAX_STEP = 0.1


def _descend(sampler: _Sampler, start: np.ndarray, k: int, dofs: list[int], ranges: np.ndarray,
             steps: int = SEARCH_STEPS) -> np.ndarray | None:
    """A configuration where pair ``k``'s meshes collide, reached from ``start`` by moving only the
    coordinates ``dofs`` (the joints between its bodies) down coal's exact mesh distance: projected
    Gauss-Newton steps within the sampling ranges, halved until the distance drops. None if the
    descent stalls (a local minimum above contact, or the joint limits) before contact."""
    lo, hi = ranges[dofs, 0], ranges[dofs, 1]
    span = np.maximum(hi - lo, 1e-9)
    flags = np.zeros((1, len(sampler.geometry_pairs)), dtype=bool)
    flags[0, k] = True
    x = start.copy()
    d, grad = sampler.mesh_distance(x, k, dofs)
    for _ in range(steps):
        if sampler.mesh_collisions(x[None, :], flags)[0, k]:
            return x
        # a coordinate at a limit that the step would push past it stays there
        stuck = ((x[dofs] <= lo) & (grad > 0)) | ((x[dofs] >= hi) & (grad < 0))
        g = np.where(stuck, 0.0, grad)
        norm2 = float(g @ g)
        if not d > 0 or norm2 < 1e-18:
            return None
        step = -(d + SEARCH_OVERSHOOT) * g / norm2
        scale = min(1.0, SEARCH_MAX_STEP / float(np.max(np.abs(step) / span)))
        for _ in range(5):
            trial = x.copy()
            trial[dofs] = np.clip(x[dofs] + scale * step, lo, hi)
            d_trial, grad_trial = sampler.mesh_distance(trial, k, dofs)
            if d_trial < d:
                x, d, grad = trial, d_trial, grad_trial
                break
            scale *= 0.5
        else:
            return None
    return x if sampler.mesh_collisions(x[None, :], flags)[0, k] else None


def _local_search(sampler: _Sampler, q: np.ndarray, caps_d: np.ndarray, k: int, dofs: list[int],
                  ranges: np.ndarray, starts: int = SEARCH_STARTS) -> np.ndarray | None:
    """A configuration where pair ``k`` collides, found by descending the exact mesh distance
    (:func:`_descend`) from the samples where its capsules came closest (within ``SEARCH_GAP``).
    None if no descent reaches contact."""
    order = np.argsort(caps_d[:, k], kind="stable")[:starts]
    for s in order[caps_d[order, k] <= SEARCH_GAP]:
        hit = _descend(sampler, q[s], k, dofs, ranges)
        if hit is not None:
            return hit
    return None


# ----------------------------------------------------------------------------------------------
# mirrors: a joint-space pair that reuses an earlier pair's network under sign flips

#: A joint-space pair mirrors an earlier one when, under a sign flip s of its joints, the exact mesh
#: labels label(P2, q) and label(P1, s·q) differ in at most this share of the samples where either
#: pair collides, ...
MIRROR_DISAGREEMENT = 0.10
#: ... every differing sample is within this distance of contact (m) on its free side (the two
#: collision surfaces coincide up to the meshes' own asymmetry), ...
MIRROR_CLEARANCE = 5e-3
#: ... and each pair collides in at least this many samples (fewer cannot tell a mirror from chance).
#: On 3000 samples, left/right twins of Solo12, Go1, G1 and Talos differ in ≤ 4.4 % of those samples,
#: all within 3.2 mm of contact; a wrong flip of the same twins in ≥ 14 %, and UR5's pairs of the same
#: shape but other bodies in 100 %.
MIRROR_MIN_COLLIDING = 20
#: A network that also serves mirrored pairs is trained from this many initialisations (the best by
#: the approximator's lost-range proxy kept): an unlucky one would cost every pair that reuses it
#: (Solo12's FL shoulder with the notch recipe: 0.43 % of its grid lost from one start, 0.33 % from two).
MIRROR_SOURCE_RESTARTS = 2
#: Configurations checked at a time; a flip is dropped as soon as it cannot pass.
_MIRROR_CHUNK = 512


@dataclass
class _Mirror:
    """An earlier pair whose network a joint-space pair reuses."""

    source: int  # index of the source among the joint-space pairs
    order: list[int]  # this pair's path joints (ids), in the order of the source's joints
    signs: tuple[int, ...]
    n_disagree: int
    n_colliding: int  # samples where either pair collides
    max_clearance: float  # largest free-side mesh distance over the differing samples (m)


def _path_sides(model, joint_a: int, joint_b: int) -> tuple[list[int], list[int]]:
    """The joints between two bodies on each side of their common ancestor, from it outward."""
    sa, sb = list(model.supports[joint_a]), list(model.supports[joint_b])
    return [j for j in sa if j not in sb], [j for j in sb if j not in sa]


def _correspondences(model, sides_1, sides_2) -> list[dict[int, int]]:
    """Joint maps source → pair that respect the kinematic structure: the joints on A's side of
    the common ancestor onto A's (or, bodies swapped, onto B's), in order outward, same joint kind."""
    (a1, b1), (a2, b2) = sides_1, sides_2
    maps = []
    for x2, y2 in ((a2, b2), (b2, a2)):
        if len(x2) == len(a1) and len(y2) == len(b1):
            m = dict(zip(a1 + b1, x2 + y2))
            if m not in maps and all(_prismatic(model, j) == _prismatic(model, m[j]) for j in m):
                maps.append(m)
    return maps


def _prismatic(model, joint: int) -> bool:
    """A prismatic joint (any axis); the others are revolute (any axis: a mirrored leg's joint may
    turn about another axis of its own frame)."""
    return model.joints[joint].shortname().startswith("JointModelP")


def _box_maps(box_1: np.ndarray, box_2: np.ndarray, sign: int, periodic_1: bool, periodic_2: bool) -> bool:
    """Whether ``sign`` maps the side ``box_2`` onto ``box_1`` (periodic sides: any full turn)."""
    if periodic_1 or periodic_2:
        return periodic_1 and periodic_2
    target = box_2 if sign > 0 else -box_2[::-1]
    return bool(np.all(np.abs(target - box_1) <= 1e-9 * max(1.0, float(np.max(np.abs(box_1))))))


def _find_mirrors(rob, bodies: list[_Body], candidates: list[tuple[int, int]], joint_pairs: list[dict],
                  q: np.ndarray, mesh: np.ndarray, ranges: np.ndarray) -> dict[int, _Mirror]:
    """For each joint-space pair, an earlier (non-mirrored) pair with as many joints whose exact mesh
    labels agree with its own under a sign flip, on the sampled configurations (module constants
    ``MIRROR_*``); the flip with the fewest differing samples, then the fewest sign changes."""
    import itertools

    from hybrid_collision.jointspace.oracle import CollisionOracle
    from hybrid_collision.jointspace.pair import JointSpacePair

    model = rob.model
    column = {(bodies[i].name, bodies[j].name): k for k, (i, j) in enumerate(candidates)}
    body_of = {b.name: b for b in bodies}
    info = []
    for pair in joint_pairs:
        a, b = body_of[pair["bodies_a"][0]], body_of[pair["bodies_b"][0]]
        ids = [model.getJointId(name) for name in pair["joints"]]
        sides = _path_sides(model, a.joint, b.joint)
        # joints standing in for mimic joints of the path: no tree structure to match them by, no mirror
        eligible = sorted(ids) == sorted(sides[0] + sides[1])
        info.append({"column": column[(a.name, b.name)], "ids": ids, "sides": sides, "eligible": eligible})
    oracles: dict[tuple, object] = {}

    def oracle(p: int, ids: list[int]):
        key = (p, tuple(ids))
        if key not in oracles:
            pair = joint_pairs[p]
            box = np.array([ranges[model.joints[j].idx_q] for j in ids])
            oracles[key] = CollisionOracle(JointSpacePair(
                rob, pair["bodies_a"], pair["bodies_b"], [model.names[j] for j in ids], box=box,
                q_rest=dict(pair["q_rest"])))
        return oracles[key]

    def periodic(j: int) -> bool:
        lo_, hi_ = ranges[model.joints[j].idx_q]
        return not _prismatic(model, j) and hi_ - lo_ >= 2 * math.pi - 1e-9

    def flips(p2: int):
        """(source, this pair's joints in the source's order, signs) to try, fewest sign changes first."""
        n2 = int(mesh[:, info[p2]["column"]].sum())
        for p1 in range(p2):
            if p1 in mirrors or not info[p1]["eligible"] or len(info[p1]["ids"]) != len(info[p2]["ids"]):
                continue
            n1 = int(mesh[:, info[p1]["column"]].sum())
            # agreeing labels leave the two counts apart by the disagreement budget plus sampling noise
            if n1 < MIRROR_MIN_COLLIDING or abs(n1 - n2) > MIRROR_DISAGREEMENT * (n1 + n2) + 4 * math.sqrt(n1 + n2):
                continue
            ids_1 = info[p1]["ids"]
            for m in _correspondences(model, info[p1]["sides"], info[p2]["sides"]):
                order = [m[j] for j in ids_1]
                for signs in sorted(itertools.product((1, -1), repeat=len(order)), key=lambda s: s.count(-1)):
                    if all(_box_maps(ranges[model.joints[j1].idx_q], ranges[model.joints[j2].idx_q], s,
                                     periodic(j1), periodic(j2)) for j1, j2, s in zip(ids_1, order, signs)):
                        yield p1, order, signs

    mirrors: dict[int, _Mirror] = {}
    for p2 in range(len(joint_pairs)):
        labels_2 = mesh[:, info[p2]["column"]]
        if labels_2.sum() < MIRROR_MIN_COLLIDING or not info[p2]["eligible"]:
            continue
        best: _Mirror | None = None
        for p1, order, signs in flips(p2):
            source = oracle(p1, info[p1]["ids"])
            qr_2 = q[:, [model.joints[j].idx_q for j in order]]
            qr_1 = source.pair.wrap(qr_2 * np.array(signs, dtype=float))
            agreement = _label_agreement(source, qr_1, labels_2)
            if agreement is None or (best is not None and agreement[1] >= best.n_disagree):
                continue
            labels_1, differ, union = agreement
            bad = np.flatnonzero(labels_1 != labels_2)
            clearance = float(np.max(np.maximum(source.distance(qr_1[bad]), oracle(p2, order).distance(qr_2[bad])))
                              ) if bad.size else 0.0
            if clearance <= MIRROR_CLEARANCE:
                best = _Mirror(p1, order, tuple(int(s) for s in signs), differ, union, clearance)
                if differ == 0:
                    break
        if best is not None:
            mirrors[p2] = best
    return mirrors


def _label_agreement(oracle, qr: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, int, int] | None:
    """``oracle``'s labels at ``qr``, how many differ from ``labels`` and in how many samples either
    collides; None as soon as the differing ones must exceed ``MIRROR_DISAGREEMENT`` of the latter."""
    n = len(labels)
    out = np.zeros(n, dtype=bool)
    differ = union = 0
    for start in range(0, n, _MIRROR_CHUNK):
        stop = min(n, start + _MIRROR_CHUNK)
        out[start:stop] = oracle.in_collision(qr[start:stop])
        differ += int(np.sum(out[start:stop] != labels[start:stop]))
        union += int(np.sum(out[start:stop] | labels[start:stop]))
        if differ > MIRROR_DISAGREEMENT * (union + n - stop):  # even if every later sample collided
            return None
    return out, differ, union


def _apply_mirror(model, pair: dict, source: dict, mirror: _Mirror, ranges: np.ndarray, samples: int) -> None:
    """Write ``mirror`` into a joint-space pair entry: joints and box in the source's order,
    ``mirror_of``, ``mirror_signs`` and the evidence in its reason."""
    names = [model.names[j] for j in mirror.order]
    pair["joints"] = names
    pair["box"] = [tuple(float(x) for x in ranges[model.joints[j].idx_q]) for j in mirror.order]
    source_name = f"{'+'.join(source['bodies_a'])}:{'+'.join(source['bodies_b'])}"
    pair["mirror_of"] = source_name
    pair["mirror_signs"] = list(mirror.signs)
    pair["mirror"] = {"n_disagree": mirror.n_disagree, "n_colliding": mirror.n_colliding,
                      "max_clearance_m": mirror.max_clearance}
    flips = ", ".join(f"{'−' if s < 0 else '+'}{a}→{b}" for s, a, b in zip(mirror.signs, names, source["joints"]))
    differ = (f"they differ in {mirror.n_disagree} ({100 * mirror.n_disagree / mirror.n_colliding:.2f} % of the "
              f"{mirror.n_colliding} where either collides), each within {1000 * mirror.max_clearance:.2f} mm of "
              "contact" if mirror.n_disagree else "none differs")
    pair["reason"] += (f". Mirror of {source_name} (its network, under the sign flips {flips}): the exact mesh "
                       f"labels agree on {samples - mirror.n_disagree} of {samples} samples; {differ} "
                       f"(allowed: ≤ {100 * MIRROR_DISAGREEMENT:.0f} % of them, within "
                       f"{1000 * MIRROR_CLEARANCE:.0f} mm); its own conservative offset is calibrated at build")


# ----------------------------------------------------------------------------------------------
# the config text


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _num(x: float) -> str:
    return repr(float(x))


def _comment(text: str, width: int = 100) -> list[str]:
    """``text`` as ``# ...`` lines of at most ``width`` characters."""
    import textwrap

    return ["# " + line for line in textwrap.wrap(text, width - 2, break_on_hyphens=False,
                                                  break_long_words=False)] or ["#"]


def _robot_table(source: dict, out_dir: Path) -> list[str]:
    def rel(p: str) -> str:
        try:
            return os.path.relpath(os.path.abspath(p), os.path.abspath(out_dir))
        except ValueError:  # another drive (Windows)
            return os.path.abspath(p)

    lines = ["[robot]"]
    if "example_robot_data" in source:
        lines.append(f"example_robot_data = {_toml_str(source['example_robot_data'])}")
        return lines
    lines.append(f"urdf = {_toml_str(rel(source['urdf']))}              # paths relative to this file")
    if source.get("srdf"):
        lines.append(f"srdf = {_toml_str(rel(source['srdf']))}")
    if source.get("package_dirs_given"):
        lines.append("package_dirs = [" + ", ".join(_toml_str(rel(d)) for d in source["package_dirs"]) + "]")
    return lines


def _render(robot, name: str, source: dict, out_dir: Path, capsule_pairs: list[dict],
            joint_pairs: list[dict], skipped: list[dict], samples: int, seed: int, threshold: str,
            srdf: str | None, out_name: str, capsule_counts: dict[str, dict]) -> str:
    from hybrid_collision import __version__

    lines = [
        f"# Collision config of robot {name!r}, written by `hybrid-collision init` (hybrid-collision {__version__}).",
        *_comment(
            f"Found by sampling: {samples} random configurations within the joint limits (seed {seed}); a pair "
            "was checked where its fitted capsules touch, with coal's exact mesh collision. Candidates: every two "
            "bodies (everything rigidly attached to one joint) not on the same joint, not parent and child, not "
            f"marked Adjacent by the SRDF ({srdf or 'none'}). Pairs with 1-3 joints between their bodies whose "
            f"capsules collide in ≥ {threshold} of the sampled configurations where the meshes are "
            "free are joint-space pairs (learned distance); the other colliding pairs are capsule pairs. "
            "Pairs whose capsules came within "
            f"{100 * SEARCH_GAP:.0f} cm but never collided were searched further by a descent on the exact mesh "
            "distance; pairs that never collided are listed as comments at the end. Review it: a pair that "
            "collides only in rare configurations may still have been missed (raise --samples)."),
        f"# Then: hybrid-collision build {out_name} -o {Path(out_name).with_suffix('.npz').name}",
        "format_version = 1",
        f"name = {_toml_str(name)}",
        "",
        *_robot_table(source, out_dir),
        "",
        "[controller]",
        "# torque_limit = 5.0             # N·m per joint (saturation keeps the torque's direction); set your actuators'",
        "",
        "[controller.capsule]             # defaults of every capsule pair (metres); per pair: d0, ke, kv keys",
        "d0 = 0.05",
        "ke = 60.0",
        "kv = 0.0",
        "",
        "[controller.joint_space]         # defaults of every joint-space pair (radians)",
        "d0 = 0.2",
        "ke = 20.0",
        "kv = 0.0",
    ]
    if capsule_counts:
        lines += ["", *_comment(f"---- {len(capsule_counts)} bodies of the capsule pairs with several capsules "
                                "(fitted by cutting the body's convex hull; their union holds every mesh face): "
                                "a pair is one row per capsule of A and capsule of B")]
        for body, item in capsule_counts.items():
            lines += [f"[capsules.{_toml_str(body)}]",
                      f"count = {item['count']}    # saves {item['volume_saved_pct']:.0f} % of the volume of one capsule"]
    if capsule_pairs:
        rows = sum(pair["rows"] for pair in capsule_pairs)
        lines += ["", f"# ---- {len(capsule_pairs)} capsule pairs ({rows} rows): the capsules of each body fitted around "
                  "every mesh on its joint"]
    for pair in capsule_pairs:
        lines += ["", *_comment(pair["reason"]), "[[capsule_pairs]]", f"a = {_toml_str(pair['a'])}",
                  f"b = {_toml_str(pair['b'])}"]
    if joint_pairs:
        lines += ["", f"# ---- {len(joint_pairs)} joint-space pairs: a learned distance in the joints between the bodies.",
                  "# A pair of one joint gets the exact distance to its collision intervals (method interval); two",
                  "# joints get the built-in configs' sizes; three joints modest sizes so that a build takes minutes:",
                  "# for a production model raise them to n_random = 100000, n_surface = 20000, grid = 60, as in the",
                  "# built-in talos config, and drop max_iter and tune_iter from the approximator (defaults 3000 and",
                  "# 2000). A pair whose exact mesh labels agree with",
                  "# an earlier pair's under sign flips of its joints (left/right legs) reuses that pair's network",
                  "# (mirror_of, mirror_signs; its own offset is still calibrated on its own samples)."]
    sources = {pair["mirror_of"] for pair in joint_pairs if pair.get("mirror_of")}
    for pair in joint_pairs:
        k = len(pair["joints"])
        name = f"{'+'.join(pair['bodies_a'])}:{'+'.join(pair['bodies_b'])}"
        restarts = f", n_restarts = {MIRROR_SOURCE_RESTARTS}" if name in sources and k > 1 else ""
        lines += ["", *_comment(pair["reason"]), "[[joint_space_pairs]]",
                  "bodies_a = [" + ", ".join(map(_toml_str, pair["bodies_a"])) + "]",
                  "bodies_b = [" + ", ".join(map(_toml_str, pair["bodies_b"])) + "]",
                  "joints = [" + ", ".join(map(_toml_str, pair["joints"])) + "]",
                  "box = [" + ", ".join(f"[{_num(lo)}, {_num(hi)}]" for lo, hi in pair["box"]) + "]"]
        if pair.get("box_note"):
            lines.insert(len(lines) - 1, f"# box: {pair['box_note']}")
        if pair["q_rest"]:
            lines.append("q_rest = { " + ", ".join(f"{j} = {_num(v)}" for j, v in pair["q_rest"].items())
                         + " }    # other joints, inside their limits (they do not move these bodies)")
        if pair.get("mirror_of"):
            lines += [f"mirror_of = {_toml_str(pair['mirror_of'])}   # its network under the sign flips below",
                      "mirror_signs = [" + ", ".join(str(int(s)) for s in pair["mirror_signs"]) + "]"]
        sizes = INIT_SIZES[k]
        lines += [f"n_random = {sizes['n_random']}",
                  f"n_surface = {sizes['n_surface']}",
                  f"grid = {sizes['grid']}"]
        if k == 1:
            # one joint: the exact distance to the collision intervals' ends, found to a fine tolerance
            width = pair["box"][0][1] - pair["box"][0][0]
            lines += [f"tolerance = {_num(min(1e-3, 1e-3 * width))}",
                      "approximator = { method = \"interval\" }    # exact: the bodies move with one joint only"]
            if robot.joint_kind(pair["joints"][0]) == "prismatic":
                # the distance is metres of the joint's travel: a d0 of radians would cover the whole range
                lines.append(f"d0 = {_num(min(0.2, 0.25 * width))}    # metres of travel: a quarter of the joint's range")
        else:
            lines += ["tolerance = 1e-3",
                      f"approximator = {{ method = \"mlp\", hidden = {HIDDEN[k]}"
                      + "".join(f", {opt}" for opt in (INIT_TRAINING[k], restarts.lstrip(", ")) if opt) + " }"]
        if restarts:
            lines.insert(len(lines) - 1, f"# n_restarts: this network also serves its mirrors; the best of "
                                         f"{MIRROR_SOURCE_RESTARTS} initialisations is kept")
    if skipped:
        lines += ["", f"# ---- {len(skipped)} pairs not modelled:"]
        for item in skipped:
            lines += _comment(f"{item['a']} : {item['b']} — {item['reason']}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------


def _load(robot, srdf, package_dirs):
    """(Robot, source for the config, SRDF path for the Adjacent entries)."""
    from hybrid_collision.robot import Robot, load_robot

    if isinstance(robot, Robot):
        source = dict(robot.source)
        return robot, source, srdf or source.get("srdf") or (
            _srdf_path_of(source["example_robot_data"]) if "example_robot_data" in source else None)
    text = str(robot)
    if not text:
        raise RobotError("give a robot: an example-robot-data name (e.g. solo12, panda) or a URDF path")
    as_path = Path(text)
    if as_path.suffix.lower() == ".urdf" or as_path.is_file() or os.sep in text:
        loaded = load_robot(urdf=as_path, srdf=srdf, package_dirs=package_dirs)
        source = dict(loaded.source)
        source["package_dirs_given"] = bool(package_dirs)
        return loaded, source, (str(srdf) if srdf is not None else None)
    if srdf is not None and not Path(srdf).is_file():
        raise RobotError(f"SRDF file not found: {str(srdf)!r}; check the path")
    loaded = load_robot(text)
    return loaded, dict(loaded.source), (str(srdf) if srdf is not None else _srdf_path_of(text))


def _thresholds(value) -> dict[int, float]:
    """The capsule-loss threshold per number of joints: :data:`LOST_RANGE_THRESHOLDS` for None, else
    the one share ``value`` for every count."""
    if value is None:
        return dict(LOST_RANGE_THRESHOLDS)
    try:
        share = float(value)
    except (TypeError, ValueError):
        share = float("nan")
    if isinstance(value, bool) or not 0.0 <= share <= 1.0:
        raise InputError(f"lost_range_threshold must be a share in [0, 1] (or None for the defaults by joint count, "
                         f"{LOST_RANGE_THRESHOLDS}), got {value!r}")
    return {k: share for k in LOST_RANGE_THRESHOLDS}


def _threshold_text(thresholds: dict[int, float]) -> str:
    """``"3 % (1-2 joints), 5 % (3 joints)"``, or ``"5 %"`` for one share."""
    groups: dict[float, list[int]] = {}
    for k, share in sorted(thresholds.items()):
        groups.setdefault(share, []).append(k)
    if len(groups) == 1:
        return f"{100 * next(iter(groups)):.0f} %"
    return ", ".join(f"{100 * share:.0f} % ({ks[0]}{'-' + str(ks[-1]) if len(ks) > 1 else ''} "
                     f"joint{'s' if ks[-1] > 1 else ''})" for share, ks in groups.items())


def init_config(robot, output=None, *, srdf=None, package_dirs=None, samples: int = DEFAULT_SAMPLES,
                seed: int = 0, lost_range_threshold: float | None = None,
                name: str | None = None, local_search: bool = True, mirrors: bool = True,
                max_capsules: int = INIT_MAX_CAPSULES, min_saving: float = INIT_MIN_SAVING,
                progress: bool | None = None, scheduler: str | None = None) -> InitResult:
    """Find a robot's collidable body pairs by sampling and write a commented collision config.

    ``robot``: an example-robot-data name, a URDF path (with ``srdf``, ``package_dirs``) or a
    :class:`~hybrid_collision.Robot`. ``output``: the TOML file to write (None: only return the text).
    ``samples``: random configurations within the joint limits (seeded by ``seed``).
    ``lost_range_threshold``: share of the mesh-free sampled configurations in which the capsules of
    a 1–3-joint pair may collide before it becomes a joint-space pair (None: :data:`LOST_RANGE_THRESHOLDS`,
    by the number of joints). ``local_search``: for pairs
    that never collided but whose capsules came within ``SEARCH_GAP``, also descend the exact mesh
    distance over the joints between the bodies from the samples where the capsules came closest
    (rare contacts). ``max_capsules``, ``min_saving``: capsules per body, chosen by
    ``fit_body_capsules`` for the bodies of pairs whose capsules overlap in some sample (1: one each).
    ``mirrors``: let a joint-space pair reuse an earlier pair's network (``mirror_of``) when their
    exact mesh labels agree under a sign flip of the joints on the sampled configurations
    (``MIRROR_*`` tolerances; joints matched by their place in the kinematic tree).
    ``scheduler``: a Dask scheduler address for the exact labelling of the samples, in chunks of
    :data:`CLUSTER_CHUNK` (None: ``$HYBRID_COLLISION_SCHEDULER``, unset or ``"local"``: this process;
    the same result either way, :mod:`hybrid_collision.parallel`).
    The sampled configurations are in ``result.q`` and the labels in ``result.mesh_collision``.
    """
    from hybrid_collision.capsules.fit import check_capsule_count, fit_body_capsules, fit_capsule, union_volume

    start = time.perf_counter()
    samples = positive_int(samples, "samples")
    max_capsules = check_capsule_count(max_capsules, "max_capsules")
    if isinstance(min_saving, bool) or not isinstance(min_saving, (int, float)) or not 0 < min_saving < 1:
        raise InputError(f"min_saving must be a share in (0, 1), got {min_saving!r}; e.g. {INIT_MIN_SAVING}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer ≥ 0, got {seed!r}")
    thresholds = _thresholds(lost_range_threshold)
    address = scheduler_address(scheduler)
    rob, source, srdf_used = _load(robot, srdf, package_dirs)
    srdf_used = os.path.normpath(srdf_used) if srdf_used else None
    model = rob.model
    label = name or rob.name
    bodies = _bodies(rob)
    adjacent = {frozenset(pair) for pair in (srdf_adjacent_links(srdf_used) if srdf_used else rob.adjacent_links)}

    skipped: list[dict] = []
    # links of one body (several links on one joint): never a pair
    for body in bodies:
        own = [model.frames[int(rob.collision_model.geometryObjects[g].parentFrame)].name for g in body.geometry_ids]
        own = list(dict.fromkeys(own))
        for i in range(len(own)):
            for j in range(i + 1, len(own)):
                skipped.append({"a": own[i], "b": own[j],
                                "reason": f"same joint ({model.names[body.joint]}): one rigid body"})
    candidates: list[tuple[int, int]] = []
    paths: dict[tuple[int, int], list[int]] = {}
    for i in range(len(bodies)):
        for j in range(i + 1, len(bodies)):
            a, b = bodies[i], bodies[j]
            path = joints_on_path(model, a.joint, b.joint)
            paths[(i, j)] = path
            if len(path) == 1:
                skipped.append({"a": a.name, "b": b.name,
                                "reason": f"parent and child (only joint {model.names[path[0]]} between them)"})
            elif any(frozenset((la, lb)) in adjacent for la in a.links for lb in b.links):
                skipped.append({"a": a.name, "b": b.name, "reason": "SRDF: Adjacent"})
            else:
                candidates.append((i, j))

    used = sorted({k for pair in candidates for k in pair})
    capsules = {bodies[k].name: [fit_capsule(rob.body_vertices(bodies[k].name))] for k in used}
    ranges = _sampling_ranges(rob)
    rng = np.random.default_rng(seed)
    q = ranges[:, 0] + (ranges[:, 1] - ranges[:, 0]) * rng.random((samples, rob.nq))
    mesh = caps = np.zeros((samples, len(candidates)), dtype=bool)
    caps_d = np.full((samples, len(candidates)), np.inf)
    found: dict[int, np.ndarray] = {}
    savings: dict[str, float] = {}  # body with several capsules → share of its capsule volume saved
    exact = 0
    if candidates:
        caps_d = _capsule_distances(_Sampler(rob, bodies, capsules, candidates), q)
        if max_capsules > 1:
            # several capsules only for the bodies of pairs whose single capsules overlap in some sample:
            # only those are checked against the meshes and can lose range (fitting is slow)
            overlap = (caps_d <= _TOUCH).any(axis=0)
            fits: dict[bytes, list] = {}  # twins (left/right links with the same mesh) are fitted once
            for k in sorted({m for c in np.flatnonzero(overlap) for m in candidates[c]}):
                body = bodies[k].name
                pieces = [np.ascontiguousarray(p) for p in rob.body_geometry_vertices(body)]
                key = hashlib.sha256(b"".join(p.tobytes() + b"|" for p in pieces)).digest()
                if key not in fits:
                    fits[key] = fit_body_capsules(pieces, max_capsules, min_saving)
                fitted = fits[key]
                if len(fitted) > 1:
                    savings[body] = 1.0 - union_volume(fitted) / capsules[body][0].volume
                    capsules[body] = fitted
            changed = [c for c, (i, j) in enumerate(candidates) if {bodies[i].name, bodies[j].name} & set(savings)]
            if changed:
                caps_d[:, changed] = _capsule_distances(
                    _Sampler(rob, bodies, capsules, [candidates[c] for c in changed]), q)
        sampler = _Sampler(rob, bodies, capsules, candidates)
        bar = _progress_bar(samples, progress)
        try:
            caps = caps_d <= _TOUCH
            mesh = _mesh_collisions(sampler, rob, bodies, capsules, q, caps, bar, address)
        finally:
            bar.close()
        if local_search:
            # rare contacts: descend the exact mesh distance from the samples where the capsules came closest
            for k, (i, j) in enumerate(candidates):
                if not mesh[:, k].any() and caps_d[:, k].min() <= SEARCH_GAP:
                    dofs = sorted({int(model.joints[p].idx_v) for p in paths[(i, j)]})
                    hit = _local_search(sampler, q, caps_d, k, dofs, ranges)
                    if hit is not None:
                        found[k] = hit
        exact = sampler.exact_checks

    lo, hi = rob.lower_limits, rob.upper_limits
    entries: list[dict] = []  # the colliding candidates, in candidate order
    for k, (i, j) in enumerate(candidates):
        a, b = bodies[i], bodies[j]
        path = paths[(i, j)]
        # the joints of q between the bodies: a mimic joint has no coordinate, it counts as its leader
        path = sorted({model.getJointId(rob.mimic_of(model.names[p]).leader) if rob.mimic_of(model.names[p])
                       else p for p in path})
        joints = [model.names[p] for p in path]
        n_mesh = int(mesh[:, k].sum())
        if n_mesh == 0 and k not in found:
            skipped.append({"a": a.name, "b": b.name,
                            "reason": f"never collided in {samples} samples (seed {seed})"
                                      + (" nor in a local search from the samples where the capsules came closest"
                                         if local_search and caps_d[:, k].min() <= SEARCH_GAP else
                                         f"; their capsules never came within {100 * SEARCH_GAP:.0f} cm")})
            continue
        if n_mesh == samples:
            skipped.append({"a": a.name, "b": b.name,
                            "reason": f"meshes collide in every one of {samples} samples: touching by design? "
                                      "(check the meshes, or mark the pair Adjacent in the SRDF)"})
            continue
        free = ~mesh[:, k]
        lost = float(np.mean(caps[free, k]))
        share = n_mesh / samples
        stats = {"mesh_collision_pct": 100 * share, "capsule_lost_pct": 100 * lost, "path_joints": joints}
        collide = (f"meshes collide in {100 * share:.2f} % of {samples} samples" if n_mesh else
                   f"meshes collide (found by a local search; in none of the {samples} samples)")
        if k in found:
            stats["collision_q"] = found[k].tolist()
        entry = {"a": a.name, "b": b.name, "path": path, "joints": joints, "lost": lost, "collide": collide,
                 "stats": stats, "joint_space": 1 <= len(path) <= 3 and lost >= thresholds[len(path)], "twin": None}
        if 1 <= len(path) <= 3:
            box, q_rest, turned = [], {}, []
            for p in path:
                idx = model.joints[p].idx_q
                box.append((float(ranges[idx, 0]), float(ranges[idx, 1])))
                if (ranges[idx, 0], ranges[idx, 1]) != (lo[idx], hi[idx]):
                    turned.append(model.names[p])
            note = "the joint limits" + (
                f"; {', '.join(turned)}: limits wider than 2π, so one full turn [-π, π] (a side of 2π wraps)"
                if turned else "")
            for jid in range(1, model.njoints):
                if jid in path or model.joints[jid].nq == 0:  # nq 0: a mimic joint, not in q
                    continue
                idx = model.joints[jid].idx_q
                if not lo[idx] <= 0.0 <= hi[idx]:
                    q_rest[model.names[jid]] = float(0.5 * (lo[idx] + hi[idx]))
            entry["pair"] = {"bodies_a": [a.name], "bodies_b": [b.name], "joints": joints, "box": box,
                             "box_note": note, "q_rest": q_rest, **stats}
        entries.append(entry)

    mirror_start = time.perf_counter()
    if mirrors:
        # twins split alike: a 2–3-joint capsule pair whose exact labels mirror those of a joint-space
        # pair (left/right legs) is the same collision problem, so it becomes a joint-space pair too
        # (its capsules' share can fall on the other side of the threshold by the capsules' asymmetry)
        learned = [e for e in entries if e["joint_space"]]
        others = [e for e in entries if not e["joint_space"] and "pair" in e]
        if learned and others:
            pool = learned + others
            for p2, mirror in _find_mirrors(rob, bodies, candidates, [e["pair"] for e in pool], q, mesh,
                                            ranges).items():
                if p2 >= len(learned) and mirror.source < len(learned):
                    pool[p2]["joint_space"], pool[p2]["twin"] = True, pool[mirror.source]
    twin_seconds = time.perf_counter() - mirror_start

    capsule_pairs: list[dict] = []
    joint_pairs: list[dict] = []
    for entry in entries:
        lost, collide, joints = entry["lost"], entry["collide"], entry["joints"]
        threshold = thresholds.get(len(entry["path"]), float("nan"))
        if entry["joint_space"]:
            if entry["twin"] is None:
                why = (f"their capsules collide in {100 * lost:.1f} % of the samples where the meshes are free "
                       f"(≥ {100 * threshold:.0f} %: capsules would lose that range of motion)")
            else:
                twin = entry["twin"]
                why = (f"their capsules collide in {100 * lost:.1f} % of the samples where the meshes are free "
                       f"(< {100 * threshold:.0f} %), but the exact labels mirror those of {twin['a']}:{twin['b']} "
                       f"(a joint-space pair, its capsules {100 * twin['lost']:.1f} %): twins are split alike")
            reason = (f"joint-space pair: {collide}; {why}; their relative placement depends only on "
                      f"{', '.join(joints)}")
            joint_pairs.append({**entry["pair"], "reason": reason})
            continue
        path = entry["path"]
        if len(path) > 3:
            why = f"{len(path)} joints between the bodies (> 3: too many for a joint-space pair)"
        else:
            why = (f"capsules collide in only {100 * lost:.1f} % of the mesh-free samples "
                   f"(< {100 * threshold:.0f} %)")
        rows = len(capsules[entry["a"]]) * len(capsules[entry["b"]])
        capsule_pairs.append({"a": entry["a"], "b": entry["b"], "reason": f"capsule pair: {collide}; {why}",
                              "rows": rows, **entry["stats"]})

    mirror_start = time.perf_counter()
    if mirrors and len(joint_pairs) > 1:
        found_mirrors = _find_mirrors(rob, bodies, candidates, joint_pairs, q, mesh, ranges)
        for p2, mirror in found_mirrors.items():
            _apply_mirror(model, joint_pairs[p2], joint_pairs[mirror.source], mirror, ranges, samples)
    mirror_seconds = time.perf_counter() - mirror_start + twin_seconds

    out_path = Path(output) if output is not None else None
    out_dir = out_path.parent if out_path is not None else Path.cwd()
    in_pairs = [body for pair in capsule_pairs for body in (pair["a"], pair["b"])]
    counts = {body: {"count": len(capsules[body]), "volume_saved_pct": 100 * savings[body]}
              for body in dict.fromkeys(in_pairs) if body in savings}
    text = _render(rob, label, source, out_dir, capsule_pairs, joint_pairs, skipped, samples, seed,
                   _threshold_text(thresholds), srdf_used,
                   out_path.name if out_path is not None else f"{label}.toml", counts)
    result = InitResult(path=str(out_path) if out_path is not None else None, robot=label, text=text,
                        capsule_pairs=capsule_pairs, joint_space_pairs=joint_pairs, skipped=skipped,
                        samples=samples, seed=int(seed), exact_checks=exact, mirror_seconds=mirror_seconds,
                        capsule_counts=counts, q=q,
                        mesh_collision={f"{bodies[i].name}:{bodies[j].name}": mesh[:, k]
                                        for k, (i, j) in enumerate(candidates)})
    if not capsule_pairs and not joint_pairs:
        raise RobotError(f"robot {label!r}: no pair of bodies collided in {samples} random configurations "
                         f"(seed {seed}); nothing to model (raise --samples if you expected some)")
    if out_path is not None:
        try:
            out_path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(out_path, text)
        except OSError as exc:
            raise InputError(f"cannot write {str(out_path)!r}: {exc}") from None
    result.seconds = time.perf_counter() - start
    return result
