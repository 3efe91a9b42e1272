"""The ``hybrid-collision`` command line (DESIGN §6)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from hybrid_collision.errors import HybridCollisionError


def _print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, default=_json_default)
    sys.stdout.write("\n")


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    """Plain-text table; ``columns`` = (key, header, format)."""
    cells = [[h for _, h, _ in columns]]
    for row in rows:
        cells.append(["" if row.get(k) is None else format(row[k], f) for k, _, f in columns])
    widths = [max(len(r[i]) for r in cells) for i in range(len(columns))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------


def cmd_robots(args) -> int:
    from hybrid_collision.config import builtin_configs, load_config

    rows = []
    for name in builtin_configs():
        cfg = load_config(name)
        rows.append(
            {
                "name": name,
                "robot": cfg.robot.example_robot_data or cfg.robot.urdf,
                "capsule_pairs": len(cfg.capsule_pairs),
                "joint_space_pairs": len(cfg.joint_space_pairs),
            }
        )
    if args.json:
        _print_json({"robots": rows})
    else:
        print(_table(rows, [("name", "config", "s"), ("robot", "robot", "s"),
                            ("capsule_pairs", "capsule pairs", "d"),
                            ("joint_space_pairs", "joint-space pairs", "d")]))
    return 0


def cmd_fit_capsules(args) -> int:
    from hybrid_collision.capsules.bodies import capsule_report
    from hybrid_collision.config import load_config

    rows = capsule_report(load_config(args.robot))
    if args.json:
        _print_json({"capsules": rows})
        return 0
    for row in rows:
        row["radius_mm"] = 1e3 * row["radius"]
        row["length_mm"] = 1e3 * row["length"]
        row["volume_cm3"] = 1e6 * row["volume"]
        row["margin_mm"] = 1e3 * row["coverage_margin"]
        pv = row.get("paper_volume")
        row["paper_cm3"] = None if pv is None else 1e6 * pv
    print(_table(rows, [("link", "link", "s"), ("source", "source", "s"), ("radius_mm", "radius mm", ".2f"),
                        ("length_mm", "length mm", ".2f"), ("volume_cm3", "volume cm³", ".1f"),
                        ("margin_mm", "coverage margin mm", ".3f"), ("paper_cm3", "paper volume cm³", ".1f")]))
    print("coverage margin = max over mesh vertices of (distance to segment − radius); ≤ 0: every vertex inside")
    return 0


# ----------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hybrid-collision",
        description="Self-collision distances, Jacobians, safety torque and C code for robots "
        "(capsules for far pairs, learned joint-space distances for close pairs).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("robots", help="list the built-in robot configs")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser("fit-capsules", help="fit conservative capsules around each link's meshes")
    p.add_argument("robot", metavar="ROBOT", help="built-in config name (e.g. solo12) or a TOML path")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_fit_capsules)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HybridCollisionError as exc:
        print(f"hybrid-collision {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
