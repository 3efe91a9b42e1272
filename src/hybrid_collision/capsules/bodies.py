"""The capsules of every body named by a config's capsule pairs: explicit, or fitted to the meshes."""

from __future__ import annotations

import math

from hybrid_collision.capsules.capsule import Capsule
from hybrid_collision.capsules.fit import fit_capsule, fit_capsules, union_coverage_margin
from hybrid_collision.capsules.model import BodyCapsules, capsules_of
from hybrid_collision.errors import ConfigError, InputError

#: The hand-picked Solo12 capsules of the paper's public code: (radius, length) in m.
PAPER_SOLO12_CAPSULES = {"UPPER_LEG": (0.025, 0.158), "LOWER_LEG": (0.015, 0.160)}


def capsule_bodies(config) -> list[str]:
    """Bodies of the capsule pairs, in first-use order."""
    bodies: list[str] = []
    for pair in config.capsule_pairs:
        for body in (pair.body_a, pair.body_b):
            if body not in bodies:
                bodies.append(body)
    return bodies


def body_capsules(robot, config) -> dict[str, BodyCapsules]:
    """The capsules of every body of the capsule pairs: the config's explicit ones, else fitted to
    every collision mesh on the body's joint (:func:`fit_capsule`, or :func:`fit_capsules` for a
    ``count``), so they contain every vertex. One :class:`Capsule`, or a tuple of several."""
    out: dict[str, BodyCapsules] = {}
    for body in capsule_bodies(config):
        spec = config.capsules.get(body)
        if spec is not None and spec.explicit:
            caps = tuple(Capsule(c.a, c.b, c.radius) for c in spec.explicit)
        elif spec is not None and spec.count is not None and spec.count > 1:
            try:
                caps = tuple(fit_capsules(robot.body_geometry_vertices(body), spec.count))
            except InputError as exc:
                raise ConfigError(f"[capsules.{body}].count = {spec.count}: {exc}") from None
        else:
            caps = (fit_capsule(robot.body_vertices(body)),)
        out[body] = caps[0] if len(caps) == 1 else caps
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
    """Per capsule: body, index (``None`` for a body's only capsule), radius, length, volume, the
    body's coverage margin (of the union of its capsules) (the ``fit-capsules --json`` keys)."""
    robot = config.robot.load()
    from hybrid_collision.config import validate_against_robot

    validate_against_robot(config, robot)
    rows = []
    for body, value in body_capsules(robot, config).items():
        caps = capsules_of(value, body)
        spec = config.capsules.get(body)
        margin = union_coverage_margin(caps, robot.body_vertices(body))
        for index, capsule in enumerate(caps):
            rows.append(
                {
                    "link": body,
                    "capsule": index if len(caps) > 1 else None,
                    "count": len(caps),
                    "source": "config" if spec is not None and spec.explicit else "fitted",
                    "radius": capsule.radius,
                    "length": capsule.length,
                    "volume": capsule.volume,
                    "coverage_margin": margin,
                    "paper_volume": paper_capsule_volume(robot.name, body) if len(caps) == 1 else None,
                    "a": capsule.a.tolist(),
                    "b": capsule.b.tolist(),
                }
            )
    return rows
