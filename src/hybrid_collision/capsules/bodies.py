"""The capsule of every body named by a config's capsule pairs: explicit, or fitted to the meshes."""

from __future__ import annotations

import math

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.fit import coverage_margin, fit_capsule

#: The hand-picked Solo12 capsules of the paper's public code (DESIGN §9): (radius, length) in m.
PAPER_SOLO12_CAPSULES = {"UPPER_LEG": (0.025, 0.158), "LOWER_LEG": (0.015, 0.160)}


def capsule_bodies(config) -> list[str]:
    """Bodies of the capsule pairs, in first-use order."""
    bodies: list[str] = []
    for pair in config.capsule_pairs:
        for body in (pair.body_a, pair.body_b):
            if body not in bodies:
                bodies.append(body)
    return bodies


def body_capsules(robot, config) -> dict[str, Capsule]:
    """One conservative capsule per body: the config's explicit capsule, else fitted to every
    collision mesh on the body's joint (so it contains every vertex)."""
    out = {}
    for body in capsule_bodies(config):
        explicit = config.capsules.get(body)
        if explicit is not None:
            out[body] = Capsule(explicit.a, explicit.b, explicit.radius)
        else:
            out[body] = fit_capsule(robot.body_vertices(body))
    return out


def paper_capsule_volume(robot_name: str, body: str) -> float | None:
    """Volume (m³) of the paper's hand-picked capsule for this body, where there is one."""
    if robot_name not in ("solo12", "solo8"):
        return None
    for suffix, (radius, length) in PAPER_SOLO12_CAPSULES.items():
        if body.endswith(suffix):
            return math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3
    return None


def capsule_report(config) -> list[dict]:
    """Per body: radius, length, volume, coverage margin (DESIGN §6 ``fit-capsules --json``)."""
    robot = config.robot.load()
    from hybrid_collision.config import validate_against_robot

    validate_against_robot(config, robot)
    rows = []
    for body, capsule in body_capsules(robot, config).items():
        rows.append(
            {
                "link": body,
                "source": "config" if body in config.capsules else "fitted",
                "radius": capsule.radius,
                "length": capsule.length,
                "volume": capsule.volume,
                "coverage_margin": coverage_margin(capsule, robot.body_vertices(body)),
                "paper_volume": paper_capsule_volume(robot.name, body),
                "a": capsule.a.tolist(),
                "b": capsule.b.tolist(),
            }
        )
    return rows
