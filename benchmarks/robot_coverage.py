"""Robot-level coverage of the default pipeline (issue 22's targets): ``init`` + ``build`` with their
defaults, then the exact coal check of the whole robot against the model.

For each robot: ``init_config`` (defaults: 3000 samples, seed 0) writes ``OUT/<robot>.toml``,
``build_model`` (defaults: seed 0, one process) builds ``OUT/<robot>.npz``; then on ``--samples``
random configurations within the joint limits (seeded by ``--seed``, not init's seed) every two
bodies that are not parent and child (a body: every collision geometry on one joint, as in
``init``) are checked with coal's exact mesh collision and compared with the model's rows:

* **missed** — a configuration where some body pair's meshes collide and no model row covering that
  pair reads ≤ 0 (a pair without any row counts as missed whenever it collides);
* **free called colliding** — among the configurations where every body pair is free, the share in
  which some row reads ≤ 0;
* **lost range per row** — among the configurations where the row's own body pairs are free, the
  share in which the row reads ≤ 0.

    .venv/bin/python benchmarks/robot_coverage.py --robots solo12 ur5 --json out.json

Prints a Markdown table; ``--json FILE`` writes every number (atomically).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import machine  # noqa: E402

from hybrid_collision.errors import HybridCollisionError  # noqa: E402
from hybrid_collision.files import atomic_write_text  # noqa: E402
from hybrid_collision.init_config import _bodies, _sampling_ranges  # noqa: E402
from hybrid_collision.robot import joints_on_path  # noqa: E402

DEFAULT_ROBOTS = ("solo12", "panda", "go1", "g1", "talos", "ur5")
DEFAULT_SAMPLES = 3000
#: Not init's seed (0): the check must not reuse the configurations init chose its pairs on.
DEFAULT_SEED = 1


class BodyPairChecker:
    """Exact coal collision of every two bodies (all geometries on one joint each) that are not
    parent and child, through Pinocchio's ``computeCollisions`` on a geometry model of those pairs."""

    def __init__(self, robot):
        self.robot = robot
        model, source = robot.model, robot.collision_model
        bodies = _bodies(robot)
        self.names: list[str] = []
        self.joints: list[frozenset] = []  # the two joint ids of each body pair
        self.geom = pin.GeometryModel()
        local: dict[int, int] = {}
        owner = []
        for i in range(len(bodies)):
            for j in range(i + 1, len(bodies)):
                a, b = bodies[i], bodies[j]
                if len(joints_on_path(model, a.joint, b.joint)) == 1:
                    continue  # parent and child
                k = len(self.names)
                self.names.append(f"{a.name}:{b.name}")
                self.joints.append(frozenset((a.joint, b.joint)))
                for g in a.geometry_ids + b.geometry_ids:
                    if g not in local:
                        local[g] = self.geom.addGeometryObject(source.geometryObjects[g])
                for ga in a.geometry_ids:
                    for gb in b.geometry_ids:
                        self.geom.addCollisionPair(pin.CollisionPair(local[ga], local[gb]))
                        owner.append(k)
        self.owner = np.array(owner, dtype=int)
        self.data = model.createData()
        self.geom_data = pin.GeometryData(self.geom)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """(N, nq) configurations → (N, body pairs) bool: the meshes collide."""
        q = np.atleast_2d(q)
        out = np.zeros((q.shape[0], len(self.names)), dtype=bool)
        for s in range(q.shape[0]):
            pin.computeCollisions(self.robot.model, self.data, self.geom, self.geom_data, q[s], False)
            hits = np.fromiter((r.isCollision() for r in self.geom_data.collisionResults), dtype=bool,
                               count=len(self.owner))
            np.logical_or.at(out[s], self.owner, hits)
        return out


def row_coverage(robot, config, model=None) -> list[set[frozenset]]:
    """For each model row (capsule rows, then joint-space pairs, as in the model), the body pairs
    it covers, each as the two joint ids of its bodies. A capsule pair of bodies with k_A and k_B
    capsules is k_A·k_B rows of the model (``model.capsule_pairs``), each covering that body pair."""
    capsule_rows = model.capsule_pairs if model is not None else config.capsule_pairs
    rows = [{frozenset((robot.body_joint(p.body_a), robot.body_joint(p.body_b)))} for p in capsule_rows]
    rows += [{frozenset((robot.body_joint(a), robot.body_joint(b))) for a in p.bodies_a for b in p.bodies_b}
             for p in config.joint_space_pairs]
    return rows


@dataclass
class CoverageCheck:
    """The model against the exact meshes on ``n`` configurations (see the module docstring)."""

    n: int
    touching: list[str]  # body pairs in collision in every configuration (touching by design): left out below
    missed_with_touching: int  # configurations missed if the touching pairs counted too
    colliding: int  # configurations with some body pair in mesh collision
    missed: int  # configurations with a colliding body pair that no row covering it reads ≤ 0
    free: int  # configurations with every body pair free
    free_called_colliding: int  # of those, the ones where some row reads ≤ 0
    pair_collisions: dict[str, int] = field(default_factory=dict)  # body pair → configurations in collision
    pair_missed: dict[str, int] = field(default_factory=dict)  # body pair → configurations missed
    unmodelled: list[str] = field(default_factory=list)  # colliding body pairs without any row
    row_lost_pct: dict[str, float] = field(default_factory=dict)  # row → lost range (%) on these configurations
    # body pair of the model (its capsule rows together) → share (%) of the free configurations in which one of
    # its rows reads ≤ 0: what each pair adds to free_called_colliding (largest first)
    false_alarm_pct: dict[str, float] = field(default_factory=dict)

    @property
    def free_called_colliding_pct(self) -> float:
        return 100.0 * self.free_called_colliding / self.free if self.free else float("nan")


def coverage_check(checker: BodyPairChecker, config, model, q: np.ndarray) -> CoverageCheck:
    """Compare the model's rows with the exact body-pair collisions at configurations ``q``.

    A body pair whose meshes collide in every configuration (``init`` skips those as touching by
    design: Talos's leg_1 and leg_3 links) is listed in ``touching`` and left out of the other
    counts; ``missed_with_touching`` counts the missed configurations with it."""
    robot = checker.robot
    config_rows = [f"{p.body_a}:{p.body_b}" for p in config.capsule_pairs] + [p.name for p in config.joint_space_pairs]
    model_rows = [f"{p.body_a}:{p.body_b}" for p in model.capsule_pairs] + [p.name for p in model.learned_pairs]
    if list(dict.fromkeys(model_rows)) != config_rows:
        raise ValueError(f"model rows {model.pair_names} are not the config's pairs {config.pair_names}")
    mesh = checker(q)  # (N, B)
    read = np.atleast_2d(model.evaluate(q, jacobians=False).distances) <= 0.0  # (N, R)
    rows = row_coverage(robot, config, model)
    index = {key: b for b, key in enumerate(checker.joints)}
    cover = np.zeros((len(checker.names), len(rows)), dtype=bool)  # body pair × row
    for r, keys in enumerate(rows):
        for key in keys:
            if key in index:
                cover[index[key], r] = True
    covered = (read.astype(np.int64) @ cover.T.astype(np.int64)) > 0  # (N, B): some covering row reads ≤ 0
    touching = mesh.all(axis=0) if len(q) > 1 else np.zeros(mesh.shape[1], dtype=bool)
    missed_with_touching = int((mesh & ~covered).any(axis=1).sum())
    mesh = mesh & ~touching
    missed = mesh & ~covered
    free = ~mesh.any(axis=1)
    lost = {}
    for r, name in enumerate(model.pair_names):
        own = cover[:, r]
        row_free = ~mesh[:, own].any(axis=1)
        lost[name] = 100.0 * float(read[row_free, r].mean()) if row_free.any() else float("nan")
    groups: dict[str, list[int]] = {}
    for r, name in enumerate(model.pair_names):
        groups.setdefault(re.sub(r"#\d+", "", name), []).append(r)
    alarms = {key: 100.0 * float(read[free][:, ix].any(axis=1).mean()) if free.any() else float("nan")
              for key, ix in groups.items()}
    names = checker.names
    return CoverageCheck(
        n=int(q.shape[0]),
        touching=[names[b] for b in np.flatnonzero(touching)],
        missed_with_touching=missed_with_touching,
        colliding=int(mesh.any(axis=1).sum()),
        missed=int(missed.any(axis=1).sum()),
        free=int(free.sum()),
        free_called_colliding=int((free & read.any(axis=1)).sum()),
        pair_collisions={names[b]: int(c) for b, c in enumerate(mesh.sum(axis=0)) if c},
        pair_missed={names[b]: int(c) for b, c in enumerate(missed.sum(axis=0)) if c},
        unmodelled=[names[b] for b in np.flatnonzero(mesh.any(axis=0) & ~cover.any(axis=1))],
        row_lost_pct=lost,
        false_alarm_pct=dict(sorted(((k, v) for k, v in alarms.items() if v > 0), key=lambda kv: -kv[1])),
    )


def random_configurations(robot, n: int, seed: int) -> np.ndarray:
    """``n`` configurations uniform within the joint limits (init's sampling ranges: a revolute
    joint wider than 2π is one full turn)."""
    ranges = _sampling_ranges(robot)
    rng = np.random.default_rng(seed)
    return ranges[:, 0] + (ranges[:, 1] - ranges[:, 0]) * rng.random((n, robot.nq))


def run_robot(name: str, out_dir: Path, samples: int, seed: int, jobs: int = 1) -> dict:
    """init + build with defaults (``jobs``: build's worker processes), then the coverage check; every
    number of one robot."""
    from hybrid_collision.build import build_model
    from hybrid_collision.config import load_config
    from hybrid_collision.init_config import init_config

    out_dir.mkdir(parents=True, exist_ok=True)
    toml, npz = out_dir / f"{name}.toml", out_dir / f"{name}.npz"
    t = time.perf_counter()
    init = init_config(name, toml, progress=False)
    init_seconds = time.perf_counter() - t
    config = load_config(toml)
    t = time.perf_counter()
    model = build_model(config, jobs=jobs)
    build_seconds = time.perf_counter() - t
    model.save(npz)
    model.set_backend("numpy")
    robot = model.robot
    t = time.perf_counter()
    checker = BodyPairChecker(robot)
    check = coverage_check(checker, config, model, random_configurations(robot, samples, seed))
    check_seconds = time.perf_counter() - t
    pairs = model.info.get("pairs", {})
    grid_lost = {k: (v.get("metrics") or {}).get("lost_range_pct") for k, v in pairs.items()}
    return {
        "robot": name,
        "config": str(toml),
        "model": str(npz),
        "init_seconds": init_seconds,
        "init_mirror_seconds": init.mirror_seconds,
        "build_seconds": build_seconds,
        "check_seconds": check_seconds,
        "capsule_pairs": len(config.capsule_pairs),
        "capsule_rows": len(model.capsule_pairs),
        "bodies_with_several_capsules": init.capsule_counts,
        "joint_space_pairs": len(config.joint_space_pairs),
        "trained_networks": sum(p.mirror_of is None for p in config.joint_space_pairs),
        "body_pairs_checked": len(checker.names),
        "samples": samples,
        "seed": seed,
        **{k: v for k, v in asdict(check).items()},
        "free_called_colliding_pct": check.free_called_colliding_pct,
        "grid_lost_range_pct": grid_lost,
        "reference_pose_warnings": model.info.get("reference_pose_warnings", []),
    }


def markdown(results: list[dict]) -> str:
    """The targets table, then the worst rows of each robot."""
    lines = ["| robot | pairs (capsule + joint space, networks) | init s | build s | configurations in collision "
             "| missed | free called colliding | largest lost range (row) |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    for r in results:
        if "error" in r:
            lines.append(f"| {r['robot']} | {r['error'][:160]} | | | | | | |")
            continue
        worst = max(r["row_lost_pct"].items(), key=lambda kv: -1 if np.isnan(kv[1]) else kv[1], default=("-", 0.0))
        lines.append(
            f"| {r['robot']} | {r['capsule_pairs']} + {r['joint_space_pairs']} ({r['trained_networks']}) "
            f"| {r['init_seconds']:.1f} | {r['build_seconds']:.0f} | {r['colliding']} / {r['n']} "
            f"| **{r['missed']}** | {r['free_called_colliding']} / {r['free']} "
            f"({r['free_called_colliding_pct']:.2f} %) | {worst[1]:.1f} % ({worst[0]}) |")
    for r in results:
        if r.get("touching"):
            lines.append("")
            lines.append(f"{r['robot']}: {len(r['touching'])} body pairs collide in every configuration (touching by "
                         f"design, left out above; with them {r['missed_with_touching']} configurations would count "
                         f"as missed): {', '.join(r['touching'])}")
        if r.get("false_alarm_pct"):
            lines.append("")
            lines.append(f"{r['robot']}: share of the free configurations each body pair's rows call colliding "
                         "(largest): " + ", ".join(f"{k} {v:.2f} %" for k, v in list(r["false_alarm_pct"].items())[:6]))
        if r.get("pair_missed"):
            lines.append("")
            lines.append(f"{r['robot']}: missed by body pair (configurations): "
                         + ", ".join(f"{k} {v}" for k, v in sorted(r["pair_missed"].items(), key=lambda kv: -kv[1]))
                         + (f"; without any row: {', '.join(r['unmodelled'])}" if r["unmodelled"] else ""))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS), help="example-robot-data names")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="random configurations checked")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of the checked configurations")
    parser.add_argument("--out", type=Path, default=Path("robot_coverage_out"), help="folder for configs and models")
    parser.add_argument("--json", type=Path, help="write every number here (JSON)")
    parser.add_argument("--jobs", type=int, default=1, help="build's worker processes (default 1, build's default)")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error("--samples must be ≥ 1")
    results = []
    for name in args.robots:
        print(f"{name}: init + build + check ...", file=sys.stderr, flush=True)
        try:
            results.append(run_robot(name, args.out, args.samples, args.seed, args.jobs))
        except HybridCollisionError as exc:  # one robot's failure is a result too; the others still run
            results.append({"robot": name, "error": f"{type(exc).__name__}: {exc}"})
            print(f"{name}: {results[-1]['error']}", file=sys.stderr, flush=True)
        else:
            r = results[-1]
            print(f"{name}: build {r['build_seconds']:.0f} s, missed {r['missed']}, free called colliding "
                  f"{r['free_called_colliding_pct']:.2f} %", file=sys.stderr, flush=True)
        if args.json:  # after every robot, so a long run keeps what it has
            from hybrid_collision.model import json_safe

            atomic_write_text(args.json, json.dumps(json_safe({"machine": machine(), "argv": sys.argv,
                                                               "results": results}), indent=1))
    print(f"machine: {machine()}\n")
    print(markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
