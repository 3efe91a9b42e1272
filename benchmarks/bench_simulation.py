"""The Solo12 stand experiments (paper §V-B): crossing-feet and shoulder motions, without and
with the safety layer — collision steps, minimum mesh distance, max safety torque, tracking RMSE,
wall time per run — and the figures (paper Fig. 8–9).

    python benchmarks/bench_simulation.py [--model solo12] [-o DIR] [--duration S] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine  # noqa: E402

import hybrid_collision as hc  # noqa: E402
from hybrid_collision.simulation.experiments import format_table, paper_experiments  # noqa: E402


def load(name: str):
    if name == "capsules":  # the 20 capsule pairs alone (no shoulder pairs)
        from hybrid_collision.build import build_capsule_model

        return build_capsule_model(hc.load_config("solo12"), hc.load_robot("solo12"))
    from hybrid_collision.model import load_model

    return load_model(name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="solo12", help="built-in model name, model file, or 'capsules'")
    parser.add_argument("-o", "--out", default=None, help="folder for fig8.png, fig9_<motion>.png, simulate.json")
    parser.add_argument("--duration", type=float, default=None, help="seconds per run (default: 2 periods, 3 s)")
    parser.add_argument("--motion", action="append", default=None, help="crossing-feet, shoulder (repeatable)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    model = load(args.model)
    motions = tuple(args.motion or ("crossing-feet", "shoulder"))
    out = paper_experiments(model, args.out, motions=motions, duration=args.duration, progress=not args.json)
    report = {"machine": machine(), "model": args.model, "rows": out["rows"], "figures": out["figures"]}
    if args.out:
        Path(args.out, "simulate.json").write_text(json.dumps(report, indent=2, allow_nan=False))
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False))
        return
    print(f"machine: {report['machine']}")
    print(f"model: {model!r}")
    print(format_table(out["rows"]))
    for r in out["rows"]:
        print(f"  {r['motion']} safety={'on' if r['safety'] else 'off'}: collided {r['collided_bodies'] or '-'}; "
              f"closest mesh pair {r['min_mesh_distance_pair']}; tracking over {r['tracking_steps']} steps; "
              f"foot RMSE {r['foot_tracking_rmse']}")
    for name, path in out["figures"].items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
