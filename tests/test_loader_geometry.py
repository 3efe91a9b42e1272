"""A robot loader's collision geometry is checked against its URDF's own, never inherited unseen.

example-robot-data's ``panda_collision`` loader replaces each URDF cylinder by ``coal.Capsule(radius,
halfLength)``; coal's constructor takes the *full* length, so each capsule is half as long as the
URDF says. The expected sizes below are read from the URDF file itself with ElementTree.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.config import parse_config
from hybrid_collision.errors import ConfigError, RobotError
from hybrid_collision.robot import GeometryWarning


def _urdf_cylinders(path: str) -> list[tuple[float, float]]:
    """(radius, length) of every collision cylinder the URDF declares, sorted."""
    root = ET.parse(path).getroot()
    out = []
    for collision in root.iter("collision"):
        for cyl in collision.iter("cylinder"):
            out.append((float(cyl.get("radius")), float(cyl.get("length"))))
    return sorted(out)


def _panda_collision_urdf() -> str:
    import example_robot_data as erd

    return erd.robots_loader.loader("panda_collision").df_path


def test_default_geometry_is_the_urdfs_own():
    robot = hc.load_robot("panda_collision")
    cylinders = sorted((g.geometry.radius, 2 * g.geometry.halfLength)
                       for g in robot.collision_model.geometryObjects if isinstance(g.geometry, coal.Cylinder))
    expected = _urdf_cylinders(_panda_collision_urdf())
    assert len(expected) > 5
    np.testing.assert_allclose(cylinders, expected, atol=1e-9)
    assert not any(isinstance(g.geometry, coal.Capsule) for g in robot.collision_model.geometryObjects)
    differences = robot.source["loader_geometry_differences"]
    assert any("Capsule" in line and "not in the URDF" in line for line in differences)
    assert any("Cylinder" in line and "missing or changed" in line for line in differences)


def test_loader_geometry_only_when_asked_and_with_a_warning():
    with pytest.warns(GeometryWarning, match="panda_collision.*loader edits the collision geometry"):
        robot = hc.load_robot("panda_collision", geometry="loader")
    capsules = [g.geometry for g in robot.collision_model.geometryObjects if isinstance(g.geometry, coal.Capsule)]
    assert capsules
    urdf_lengths = {round(length, 9) for _, length in _urdf_cylinders(_panda_collision_urdf())}
    # the loader's capsules are half the URDF's cylinder length: what the default refuses to inherit
    assert all(round(4 * c.halfLength, 9) in urdf_lengths for c in capsules)
    assert robot.source["geometry"] == "loader"


def test_unedited_loader_reports_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeometryWarning)
        robot = hc.load_robot("solo12", geometry="loader")
    assert "loader_geometry_differences" not in robot.source
    assert robot.source == {"example_robot_data": "solo12", "geometry": "loader"}
    assert hc.load_robot("solo12").source == {"example_robot_data": "solo12"}


def test_bad_geometry_source_is_refused():
    with pytest.raises(RobotError, match="geometry must be one of 'urdf', 'loader'"):
        hc.load_robot("solo12", geometry="mesh")


def _config(robot_table: str) -> dict:
    import tomllib

    return tomllib.loads("format_version = 1\nname = \"t\"\n" + robot_table + '\n[[capsule_pairs]]\na = "FL_UPPER_LEG"\nb = "FR_UPPER_LEG"\n')


def test_config_geometry_key():
    cfg = parse_config(_config('[robot]\nexample_robot_data = "solo12"\ngeometry = "loader"'))
    assert cfg.robot.geometry == "loader"
    assert parse_config(_config('[robot]\nexample_robot_data = "solo12"')).robot.geometry == "urdf"
    with pytest.raises(ConfigError, match=r'\[robot\]\.geometry must be "urdf"'):
        parse_config(_config('[robot]\nexample_robot_data = "solo12"\ngeometry = "coal"'))
    with pytest.raises(ConfigError, match="example_robot_data robots only"):
        parse_config(_config('[robot]\nurdf = "x.urdf"\ngeometry = "loader"'))
