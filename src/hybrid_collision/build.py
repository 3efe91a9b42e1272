"""The whole pipeline: config → fitted capsules, sampled datasets, trained and calibrated
approximators → :class:`HybridCollisionModel` (docs/architecture.md)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from hybrid_collision.logs import report as _log
from hybrid_collision.capsules.bodies import body_capsules
from hybrid_collision.capsules.model import CapsulePair, pair_rows
from hybrid_collision.config import CollisionConfig, validate_against_robot
from hybrid_collision.model import HybridCollisionModel, LearnedPair, PairGains
from hybrid_collision.parallel import LOCAL, map_ordered, scheduler_address

#: Rounds of local sampling and refit for a reference pose a learned pair calls colliding.
POSE_ROUNDS = 3


def capsule_rows(config: CollisionConfig, capsules) -> list[tuple[CapsulePair, object]]:
    """Every capsule row with its config pair's gains: k_A · k_B rows per pair (:func:`pair_rows`)."""
    return [(row, p.gains) for p in config.capsule_pairs for row in pair_rows(p.body_a, p.body_b, capsules)]


def pair_gains(config: CollisionConfig, capsules=None) -> PairGains:
    """Per-row d0, ke, kv in the model's row order (capsule rows, then joint-space pairs); a config
    pair's gains apply to all its rows (``capsules`` given: one row per capsule pair of its bodies)."""
    rows = capsule_rows(config, capsules) if capsules is not None else [(None, p.gains) for p in config.capsule_pairs]
    gains = [g for _, g in rows] + [p.gains for p in config.joint_space_pairs]
    return PairGains(
        d0=np.array([g.d0 for g in gains]), ke=np.array([g.ke for g in gains]), kv=np.array([g.kv for g in gains])
    )


def assemble_model(config: CollisionConfig, robot, capsules, learned: list[LearnedPair], info=None):
    """A model from its parts, gains and torque limit from the config."""
    return HybridCollisionModel(
        name=config.name,
        robot=robot,
        robot_source=config.robot,
        capsule_pairs=[row for row, _ in capsule_rows(config, capsules)],
        capsules=capsules,
        learned_pairs=learned,
        gains=pair_gains(config, capsules),
        torque_limit=config.torque_limit,
        info=info,
    )


def build_capsule_model(config: CollisionConfig, robot=None) -> HybridCollisionModel:
    """The capsule pairs of a config alone (no sampling, no training): fast."""
    from dataclasses import replace

    robot = robot or config.robot.load()
    validate_against_robot(config, robot)
    capsule_config = replace(config, joint_space_pairs=())
    return assemble_model(capsule_config, robot, body_capsules(robot, config), [])


def build_model(
    config: CollisionConfig | str,
    seed: int = 0,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool | None = None,
    datasets: dict | None = None,
    calibration_search: bool = True,
    pose_rounds: int = POSE_ROUNDS,
) -> HybridCollisionModel:
    """Fit the capsules, sample every joint-space pair, train and calibrate its approximator,
    and assemble the model. Mirrored pairs (``mirror_of``) reuse their source's approximator.
    ``jobs`` local processes build the learned pairs that many at a time (each pair's oracle in its
    own process; a lone pair gets the ``jobs`` processes for its oracle's large batches), or the Dask
    ``scheduler`` (None: ``$HYBRID_COLLISION_SCHEDULER``, unset: local;
    :mod:`hybrid_collision.parallel`) checks the sampled configurations of one pair at a time: the
    same model either way.

    ``calibration_search``: refine each offset by searching, with the exact mesh oracle, for
    colliding configurations the approximator predicts free (slower, smaller lost range); without
    it the offset rests on the sampled points and the tangent margin alone.
    ``datasets`` may hold already-sampled datasets by pair name (they are not re-sampled);
    the sampled and trained results per pair are recorded in ``model.info``, with the defaults
    taken from the joint limits (``info["pairs"][name]["defaults"]``). The config is checked
    against the robot (:func:`validate_against_robot`) before anything is fitted or sampled.

    Reference poses: every learned pair is checked at its rest pose and at the SRDF's group
    states (:func:`check_pose`). A free pose the calibrated model calls colliding (value ≤ 0) gets
    up to ``pose_rounds`` rounds of local samples and a refit (:func:`free_reference_poses`; 0:
    check only); one still called colliding, or whose meshes collide, is listed in
    ``info["reference_pose_warnings"]`` (with the advice) and warned about
    (:class:`ReferencePoseWarning`); every entry is in ``info["pairs"][name]["reference_poses"]``.
    """
    import time

    from hybrid_collision.config import load_config
    from hybrid_collision.validation import int_at_least

    if not isinstance(config, CollisionConfig):
        config = load_config(config)
    pose_rounds = int_at_least(pose_rounds, "pose_rounds", 0)
    jobs = int_at_least(jobs, "jobs", 1)
    robot = config.robot.load()
    defaults = validate_against_robot(config, robot)
    start = time.perf_counter()
    capsules = body_capsules(robot, config)
    _log(progress, f"capsules: {len(capsules)} bodies fitted ({time.perf_counter() - start:.1f} s)")
    trained: dict[str, object] = {}
    info: dict = {"seed": seed, "pairs": {}, "reference_pose_warnings": []}
    address = scheduler_address(scheduler)
    # the learned pairs side by side in ``jobs`` local processes (each pair's oracle then in its own
    # process, on its threads), sources first, then the mirrors of their fits; one at a time with a
    # cluster, whose workers take the oracle's chunks. The same model either way.
    pair_jobs = jobs if address is None else 1
    sources = [p for p in config.joint_space_pairs if p.mirror_of is None]
    mirrors = [p for p in config.joint_space_pairs if p.mirror_of is not None]
    for task, group in ((_learn_pair, sources), (_calibrate_mirror, mirrors)):
        here = pair_jobs <= 1 or len(group) <= 1  # in this process: the loaded robot, the oracle on `jobs`
        settings = dict(seed=seed, jobs=jobs if here else 1, scheduler=address or LOCAL, progress=progress,
                        calibration_search=calibration_search, pose_rounds=pose_rounds)
        tasks = [(config, p.name, trained.get(p.mirror_of), (datasets or {}).get(p.name), defaults[p.name],
                  settings, robot if here else None) for p in group]
        for pair, (approx, summary) in zip(group, map_ordered(task, tasks, jobs=1 if here else pair_jobs)):
            trained[pair.name] = approx
            info["pairs"][pair.name] = summary
            info["reference_pose_warnings"] += _warn_poses(summary["reference_poses"])
    learned = []
    for pair in config.joint_space_pairs:
        signs = np.array(pair.mirror_signs, dtype=float) if pair.mirror_of else np.ones(len(pair.joints))
        learned.append(LearnedPair(
            name=pair.name, joints=tuple(pair.joints),
            indices=np.array([robot.joint_index(j) for j in pair.joints], dtype=int),
            signs=signs, approximator=trained[pair.name], source=pair.mirror_of or pair.name,
        ))
    info["build_seconds"] = time.perf_counter() - start
    return assemble_model(config, robot, capsules, learned, info=info)


def _learn_pair(config: CollisionConfig, name: str, _source, dataset, defaults: dict, settings: dict,
                robot=None):
    """Sample, train and calibrate one learned pair of ``config`` (not a mirror), then free its
    reference poses: ``(approximator, summary for info["pairs"])``. A task of :func:`build_model`,
    run in this process (``robot`` given) or in a worker (the robot loaded there)."""
    import time

    from hybrid_collision.jointspace.oracle import CollisionOracle
    from hybrid_collision.learning import pair_from_config, sample_pair, train_pair

    robot = config.robot.load() if robot is None else robot
    pair = next(p for p in config.joint_space_pairs if p.name == name)
    seed, progress, search = settings["seed"], settings["progress"], settings["calibration_search"]
    t = time.perf_counter()
    if dataset is None:
        dataset = sample_pair(robot, pair, seed=seed, jobs=settings["jobs"], progress=progress,
                              scheduler=settings["scheduler"])
    t_sample = time.perf_counter() - t
    oracle = CollisionOracle(pair_from_config(robot, pair))

    def refit(data, show=False):
        return train_pair(data, pair.approximator.method, pair.approximator.options, seed=seed,
                          oracle=oracle.in_collision if search else None, progress=show)

    result = refit(dataset, show=progress)
    states = srdf_reference_states(robot)
    poses = reference_poses(robot, oracle.pair, states)
    entries = [check_pose(oracle.pair, result.approximator, oracle, p, pair.gains.d0) for p in poses]
    targets = [np.array(e["q"]) for e in entries if e["status"] == "called_colliding"]
    targets += _mirror_targets(robot, config, pair, result.approximator, oracle, states)
    rounds = 0
    if targets and settings["pose_rounds"]:
        _log(progress, f"{pair.name}: {len(targets)} reference pose(s) called colliding while free: "
                       "sampling near them and refitting")
        dataset, result, rounds = free_reference_poses(dataset, result, oracle, targets, refit,
                                                       rounds=settings["pose_rounds"], seed=seed)
        entries = _recheck(entries, poses, oracle, result.approximator, pair.gains.d0, rounds)
    summary = result.summary()
    summary.update(sample_seconds=t_sample, train_seconds=time.perf_counter() - t - t_sample,
                   oracle_calls=dataset.meta.get("oracle_calls"), defaults=defaults,
                   reference_poses=entries, pose_rounds=rounds,
                   pose_samples={"rows": int(dataset.meta.get("reference_pose_rows", 0)),
                                 "surface": int(dataset.meta.get("reference_pose_surface", 0))})
    lost = result.metrics.lost_range_pct if result.metrics else float("nan")
    fn = result.metrics.false_negatives if result.metrics else -1
    _log(progress, f"{pair.name}: {result.approximator.architecture}, offset {result.calibration.offset:.4f} rad, "
                   f"lost range {lost:.2f} %, grid false negatives {fn} "
                   f"(sample {t_sample:.1f} s, train {summary['train_seconds']:.1f} s)")
    return result.approximator, summary


def _calibrate_mirror(config: CollisionConfig, name: str, source, dataset, defaults: dict, settings: dict,
                      robot=None):
    """Calibrate the own offset of a mirrored pair of ``config`` on its own samples, its fit being
    its source's ``source`` under the sign flips: ``(approximator, summary)``. A task of
    :func:`build_model`, like :func:`_learn_pair`."""
    import time

    from hybrid_collision.jointspace.oracle import CollisionOracle
    from hybrid_collision.learning import pair_from_config, recalibrate_mirrored, sample_pair

    robot = config.robot.load() if robot is None else robot
    by_name = {p.name: p for p in config.joint_space_pairs}
    pair = by_name[name]
    seed, progress, search = settings["seed"], settings["progress"], settings["calibration_search"]
    t = time.perf_counter()
    # a mirrored pair is recalibrated with its source's calibration settings
    source_settings = by_name[pair.mirror_of].approximator.options.get("calibration")
    if dataset is None:
        dataset = sample_pair(robot, pair, seed=seed, jobs=settings["jobs"], progress=progress,
                              scheduler=settings["scheduler"])
    oracle = CollisionOracle(pair_from_config(robot, pair))
    signs = np.array(pair.mirror_signs, dtype=float)
    _log(progress, f"{pair.name}: mirror of {pair.mirror_of}, calibrating its own offset"
                   + (" (a search of the collision surface with the exact oracle)" if search else ""))
    result = recalibrate_mirrored(source, dataset, pair.mirror_signs,
                                  oracle=(lambda q, o=oracle, s=signs: o.in_collision(np.asarray(q) * s))
                                  if search else None,
                                  seed=seed, calibration=source_settings)
    entries = [check_pose(oracle.pair, result.approximator, oracle, p, pair.gains.d0, signs=signs)
               for p in reference_poses(robot, oracle.pair, srdf_reference_states(robot))]
    for e in entries:
        if e["status"] == "called_colliding":
            e["notes"].append(f"a mirrored pair: its fit is {pair.mirror_of}'s (sampled near this pose's "
                              "mirror image there); to fit this pair on its own, drop mirror_of")
    summary = {**result.summary(), "mirror_of": pair.mirror_of, "sample_seconds": time.perf_counter() - t,
               "defaults": defaults, "reference_poses": entries}
    _log(progress, f"{pair.name}: mirror of {pair.mirror_of}, own offset {result.calibration.offset:.4f} rad "
                   f"({time.perf_counter() - t:.1f} s)")
    return result.approximator, summary


def srdf_reference_states(robot) -> list:
    """The group states of the SRDF the robot was loaded with (none without one)."""
    from hybrid_collision.srdf import read_group_states, robot_srdf_path

    path = robot_srdf_path(robot)
    return read_group_states(path) if path is not None else []


def _mirror_targets(robot, config, source, approx, oracle, states) -> list[np.ndarray]:
    """The reference poses of the pairs mirroring ``source``, in its coordinates (signs · qR),
    that its fit calls colliding (before their own offset) while its meshes are free there."""
    from hybrid_collision.learning import pair_from_config

    out = []
    for cfg in config.joint_space_pairs:
        if cfg.mirror_of != source.name:
            continue
        mirror = pair_from_config(robot, cfg)
        signs = np.array(cfg.mirror_signs, dtype=float)
        for pose in reference_poses(robot, mirror, states):
            qr = mirror.project(pose.q)
            x = oracle.pair.wrap(qr[None, :] * signs)
            if (mirror.in_box(qr[None, :])[0] and oracle.pair.in_box(x)[0] and approx.predict(x)[0] <= 0.0
                    and not oracle.in_collision(x)[0]):
                out.append(x[0])
    return out


def _recheck(entries: list[dict], poses, oracle, approx, d0: float, rounds: int) -> list[dict]:
    """The entries again with the refitted ``approx``; a pose called colliding before and free
    now is ``"fixed"``."""
    out = []
    for entry, pose in zip(entries, poses):
        if entry["status"] not in ("free", "called_colliding"):
            out.append(entry)
            continue
        new = check_pose(oracle.pair, approx, oracle, pose, d0)
        if entry["status"] == "called_colliding":
            new["value_before"] = entry["value"]
            if new["status"] == "free":
                new["status"] = "fixed"
                new["notes"].append(f"called colliding by the first fit (value {entry['value']:.4g} rad); free after "
                                    f"{rounds} round(s) of samples near it")
        out.append(new)
    return out


def _warn_poses(entries: list[dict]) -> list[dict]:
    """Warn about the entries still called colliding or in collision, add the advice to them,
    and return them."""
    problems = []
    for e in entries:
        if e["status"] == "called_colliding":
            e["advice"] = POSE_ADVICE
            message = (f"{e['pair']}: reference pose {e['pose']!r} (q = {np.round(e['q'], 4).tolist()} over "
                       f"{e['joints']}) is called colliding (model {e['value']:.4g} rad) while the meshes are "
                       f"{e['clearance'] * 1000:.2f} mm apart; {POSE_ADVICE}")
        elif e["status"] == "in_collision":
            message = (f"{e['pair']}: reference pose {e['pose']!r} (q = {np.round(e['q'], 4).tolist()} over "
                       f"{e['joints']}): {e['notes'][-1]}")
        else:
            continue
        warnings.warn(message, ReferencePoseWarning, stacklevel=3)
        problems.append(e)
    return problems


# ---------------------------------------------------------------------------- reference poses
#: Directions explored from such a pose per joint of the pair in the first round (doubled each round).
POSE_DIRECTIONS_PER_JOINT = 8
#: Steps of the outward march along each direction (lengths double from the first).
POSE_MARCH_STEPS = 8
#: The advice of a pose a learned pair still calls colliding while its meshes are free.
POSE_ADVICE = ("raise the pair's n_surface (more surface samples near this pose) or the rounds "
               "(`build --pose-rounds`), or reduce d0/ke for this pair, or list the pose as known-close "
               "(the safety layer pushes there)")
#: The note of an SRDF reference pose whose meshes collide.
POSE_IN_COLLISION = ("the robot's own reference pose is in collision (the exact meshes of the pair's bodies "
                     "intersect there): a problem of the URDF's geometry or of its SRDF pose, not of the model; "
                     "it is not 'fixed'")
#: The note of a config rest pose whose meshes collide.
REST_IN_COLLISION = ("the config's rest pose is in collision (the exact meshes of the pair's bodies intersect "
                     "there): choose q_rest where they are apart; it is not 'fixed'")


class ReferencePoseWarning(UserWarning):
    """A reference pose a learned pair calls colliding (or whose meshes collide)."""


@dataclass
class ReferencePose:
    """A pose every learned pair is checked at: the config's rest pose or an SRDF group state."""

    name: str
    source: str  # "q_rest" (the pair's rest configuration) or the SRDF file
    q: np.ndarray  # (nq,) actuated configuration
    ignored_joints: list[str] = field(default_factory=list)  # SRDF joint names the robot lacks


def reference_poses(robot, pair, states) -> list[ReferencePose]:
    """The rest pose of ``pair`` (its ``q_rest``; the pair's own joints at their default rest
    value) and each SRDF group state in ``states`` completed by that rest pose."""
    from hybrid_collision.srdf import pose_configuration

    poses = [ReferencePose("q_rest", "q_rest", pair.q_rest.copy())]
    for state in states:
        q, ignored = pose_configuration(state, robot, pair.q_rest)
        poses.append(ReferencePose(state.name, state.path, q, ignored))
    return poses


def check_pose(pair, approx, oracle, pose: ReferencePose, d0: float, signs=None) -> dict:
    """The report entry of one reference pose on one learned pair: ``status`` is ``"free"``
    (model > 0), ``"called_colliding"`` (model ≤ 0, meshes free), ``"in_collision"`` (meshes
    collide) or ``"outside_box"`` (not checked); with the pose's qR, the model value (rad), the
    exact mesh clearance (m) and notes."""
    qr = pair.project(pose.q)
    entry = {"pair": pair.name, "pose": pose.name, "source": pose.source, "joints": list(pair.joints),
             "q": qr.tolist(), "notes": []}
    if pose.ignored_joints:
        entry["notes"].append(f"joints of the SRDF state that the robot does not have, ignored: "
                              f"{', '.join(pose.ignored_joints)}")
    moved = pair.held_joints_moved(pose.q)
    if moved:
        entry["notes"].append(f"the pose moves {', '.join(moved)}, held at q_rest by this pair: "
                              "checked with them at q_rest")
    if not pair.in_box(qr[None, :])[0]:
        entry.update(status="outside_box", value=None, clearance=None)
        entry["notes"].append(f"outside the pair's box {pair.box.tolist()}: not checked")
        return entry
    x = qr[None, :] if signs is None else qr[None, :] * signs
    value = float(approx.predict(x)[0])
    colliding = bool(oracle.in_collision(qr[None, :])[0])
    clearance = float(oracle.distance(qr[None, :])[0])
    entry.update(value=value, clearance=clearance, within_d0=bool(value < d0))
    if colliding:
        entry["status"] = "in_collision"
        entry["notes"].append(REST_IN_COLLISION if pose.source == "q_rest" else POSE_IN_COLLISION)
    elif value <= 0.0:
        entry["status"] = "called_colliding"
    else:
        entry["status"] = "free"
    return entry


def _pose_samples(oracle, qr: np.ndarray, reach: float, n_directions: int, tolerance: float,
                  rng: np.random.Generator):
    """Labelled configurations and surface points around a free pose ``qr``: a march outwards
    along ``n_directions`` directions (±each joint axis, the rest random) with steps doubling from
    ``reach``/16 to 8 × ``reach``, stopped at the first colliding step, whose bracket is bisected
    to ``tolerance`` (the same oracle labels everything). Returns (q, in_collision, SurfaceSample)."""
    from hybrid_collision.jointspace.sampling import SurfaceSample, bisect

    pair = oracle.pair
    k = pair.k
    axes = np.vstack([np.eye(k), -np.eye(k)])
    extra = rng.normal(size=(max(n_directions - 2 * k, 0), k))
    directions = np.vstack([axes, extra / np.linalg.norm(extra, axis=1, keepdims=True)])
    steps = max(reach / 16.0, 2.0 * tolerance) * 2.0 ** np.arange(POSE_MARCH_STEPS)
    march = pair.wrap(qr[None, None, :] + steps[None, :, None] * directions[:, None, :])  # (D, S, k)
    inside = pair.in_box(march.reshape(-1, k)).reshape(march.shape[:2])
    inside = np.cumprod(inside, axis=1).astype(bool)  # a direction stops where it leaves the box
    flags = np.zeros(inside.shape, dtype=bool)
    flags[inside] = oracle.in_collision(march[inside])
    hit = flags.any(axis=1)
    first = np.argmax(flags, axis=1)
    keep = inside & (np.arange(len(steps))[None, :] <= np.where(hit, first, len(steps))[:, None])
    q = np.vstack([qr[None, :], march[keep]])
    c = np.concatenate([[False], flags[keep]])
    rows = np.flatnonzero(hit)
    if rows.size == 0:
        return q, c, SurfaceSample.empty(k)
    q_in = march[rows, first[rows]]
    q_out = np.where((first[rows] == 0)[:, None], qr[None, :], march[rows, np.maximum(first[rows] - 1, 0)])
    return q, c, bisect(oracle, q_in, q_out, tolerance)


def _augmented(dataset, oracle, q_new: np.ndarray, c_new: np.ndarray, found):
    """``dataset`` with more labelled rows and surface points, every dS label (rows and grid)
    recomputed against the enlarged surface, as :func:`sample_dataset` labels them."""
    from dataclasses import replace as _replace

    from hybrid_collision.jointspace.grid import JointSpaceGrid, grid_points
    from hybrid_collision.jointspace.signed_distance import SurfaceDistance, surface_normals

    box = dataset.joint_box
    r = dataset.n_random
    q_rand = np.concatenate([dataset.q[:r], q_new])
    c_rand = np.concatenate([dataset.in_collision[:r], c_new])
    surface = np.concatenate([dataset.surface, found.surface])
    inside = np.concatenate([dataset.surface_inside, found.inside])
    outside = np.concatenate([dataset.surface_outside, found.outside])
    c_surf = np.concatenate([dataset.in_collision[r:], oracle.in_collision(found.surface)])
    normals = surface_normals(surface, box, inside, outside)
    field_ = SurfaceDistance(surface, box, normals=normals)
    sd = field_.signed(q_rand, c_rand)
    grid = dataset.grid
    if grid is not None:
        d = field_.signed(grid_points(grid.axes), grid.in_collision.ravel()).d.reshape(grid.shape)
        grid = JointSpaceGrid(axes=grid.axes, in_collision=grid.in_collision, d=d)
    m = len(surface)
    meta = dict(dataset.meta, n_random=len(q_rand), n_surface=m,
                oracle_calls=int(dataset.meta.get("oracle_calls") or 0) + len(q_new) + 2 * len(found))
    meta["reference_pose_rows"] = int(meta.get("reference_pose_rows", 0)) + len(q_new)
    meta["reference_pose_surface"] = int(meta.get("reference_pose_surface", 0)) + len(found)
    return _replace(dataset, q=np.concatenate([q_rand, surface]), d=np.concatenate([sd.d, np.zeros(m)]),
                    jacobian=np.concatenate([sd.jacobian, normals]), in_collision=np.concatenate([c_rand, c_surf]),
                    witness=np.concatenate([sd.witness, surface]), surface=surface, surface_inside=inside,
                    surface_outside=outside, surface_normal=normals, meta=meta, grid=grid)


def _false_negatives(result) -> int:
    return result.metrics.false_negatives if result.metrics is not None else 0


def free_reference_poses(dataset, result, oracle, targets: list[np.ndarray], refit, *, rounds: int = POSE_ROUNDS,
                         seed: int = 0):
    """Refit a learned pair until it calls none of the free poses ``targets`` (qR each, in the
    coordinates of ``oracle``) colliding, or ``rounds`` rounds have passed.

    Each round adds, around every pose still called colliding, the samples of
    :func:`_pose_samples` (twice the directions of the round before), relabels the dataset and
    calls ``refit(dataset) → TrainResult`` (fit and conservative calibration, with the exact
    oracle when the build has one). A refit is kept only if it leaves no more false negatives on
    the held-out grid than the fit it replaces, and calls fewer of the poses colliding or raises
    the lowest model value among them. Returns (dataset, result, rounds run).
    """
    rng = np.random.default_rng(seed)
    tolerance = float(dataset.meta.get("tolerance", 1e-3))
    targets = [np.asarray(t, dtype=float) for t in targets]

    def values(res) -> np.ndarray:
        return np.array([res.approximator.predict(t[None, :])[0] for t in targets])

    best = values(result)
    done = 0
    for round_ in range(rounds):
        open_ = np.flatnonzero(best <= 0.0)
        if open_.size == 0:
            break
        done += 1
        field_ = dataset.surface_distance()
        parts_q, parts_c, found = [], [], []
        for i in open_:
            reach = float(field_.nearest(targets[i][None, :])[0][0, 0]) if len(dataset.surface) else 0.1
            q, c, s = _pose_samples(oracle, targets[i], max(reach, 4.0 * tolerance),
                                    POSE_DIRECTIONS_PER_JOINT * oracle.pair.k * 2 ** round_, tolerance, rng)
            parts_q.append(q), parts_c.append(c), found.append(s)
        from hybrid_collision.jointspace.sampling import SurfaceSample

        dataset = _augmented(dataset, oracle, np.vstack(parts_q), np.concatenate(parts_c),
                             SurfaceSample.concatenate(found))
        candidate = refit(dataset)
        now = values(candidate)
        better = (np.count_nonzero(now <= 0) < np.count_nonzero(best <= 0)
                  or now[open_].min() > best[open_].min())
        if _false_negatives(candidate) <= _false_negatives(result) and better:
            result, best = candidate, now
    return dataset, result, done
