"""Per-configuration time of the 20 Solo12 capsule pairs (distances + Jacobians) in Python,
single q and a batch of 10 000, beside coal's exact mesh distance for the same 20 pairs.

    python benchmarks/bench_capsules.py [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_seconds  # noqa: E402

import hybrid_collision as hc  # noqa: E402
from hybrid_collision.build import build_capsule_model  # noqa: E402


def coal_mesh_distances(robot, pairs, data, geom_data, q):
    """Exact mesh distance of every pair (min over the geometries of both bodies)."""
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, geom_data, q)
    out = []
    for ids_a, ids_b in pairs:
        best = np.inf
        for ga in ids_a:
            for gb in ids_b:
                oa = robot.collision_model.geometryObjects[ga]
                ob = robot.collision_model.geometryObjects[gb]
                ta = coal.Transform3s(geom_data.oMg[ga].rotation, geom_data.oMg[ga].translation)
                tb = coal.Transform3s(geom_data.oMg[gb].rotation, geom_data.oMg[gb].translation)
                best = min(best, coal.distance(oa.geometry, ta, ob.geometry, tb,
                                               coal.DistanceRequest(), coal.DistanceResult()))
        out.append(best)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    robot = hc.load_robot("solo12")
    model = build_capsule_model(hc.load_config("solo12"), robot)
    rng = np.random.default_rng(0)
    q_batch = rng.uniform(-np.pi, np.pi, (10_000, robot.nq))
    q_one = q_batch[0]
    single = median_seconds(lambda: model.evaluate(q_one), repeat=7, number=200)
    batch = median_seconds(lambda: model.evaluate(q_batch), repeat=3) / len(q_batch)
    pairs = [(robot.body_geometry_ids(p.body_a), robot.body_geometry_ids(p.body_b)) for p in model.capsule_pairs]
    data, geom_data = robot.model.createData(), pin.GeometryData(robot.collision_model)
    qs = iter(np.tile(q_batch[:50], (100, 1)))
    coal_time = median_seconds(lambda: coal_mesh_distances(robot, pairs, data, geom_data, next(qs)), repeat=5, number=10)
    result = {
        "machine": machine(),
        "pairs": len(pairs),
        "python_us": single * 1e6,
        "python_batch_us": batch * 1e6,
        "coal_mesh_us": coal_time * 1e6,
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"machine: {result['machine']}")
        print(f"Solo12, {len(pairs)} capsule pairs, distances + Jacobians, per configuration:")
        print(f"  python, single q         {result['python_us']:10.1f} µs")
        print(f"  python, batch of 10 000  {result['python_batch_us']:10.1f} µs")
        print(f"  coal exact mesh distance {result['coal_mesh_us']:10.1f} µs  (same 20 pairs, distances only)")


if __name__ == "__main__":
    main()
