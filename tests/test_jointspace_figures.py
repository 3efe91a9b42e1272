"""Figures of paper Fig. 2 / Fig. 3 are written (small grids here)."""

import pytest

import hybrid_collision as hc
from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.dataset import sample_dataset
from hybrid_collision.jointspace.figures import figure_cartesian_distance, figure_joint_space_distance
from hybrid_collision.jointspace.presets import solo12_shoulder


@pytest.fixture(scope="module")
def solo():
    return hc.load_robot("solo12")


def _is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_fig2_and_fig3(solo, tmp_path):
    pair = solo12_shoulder(solo, "FL", 2)
    out = figure_cartesian_distance(tmp_path / "fig2.png", pair, resolution=16)
    assert out == tmp_path / "fig2.png" and _is_png(out)
    ds = sample_dataset(pair, 800, 80, seed=0, grid=20, progress=False)
    out = figure_joint_space_distance(tmp_path / "fig3.png", ds)
    assert _is_png(out)


def test_fig3_3d_slices(solo, tmp_path):
    pair = solo12_shoulder(solo, "FL", 3)
    ds = sample_dataset(pair, 800, 80, seed=0, progress=False)
    with pytest.raises(InputError, match="pair="):
        figure_joint_space_distance(tmp_path / "x.png", ds)
    out = figure_joint_space_distance(tmp_path / "fig3_3d.png", ds, pair=pair, resolution=12, slices=3)
    assert _is_png(out)
    with pytest.raises(InputError, match="2-D"):
        figure_cartesian_distance(tmp_path / "y.png", pair)
