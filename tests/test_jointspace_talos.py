"""Talos left shoulder (paper Fig. 7): bounded joint ranges, the oracle and the sampling work."""

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.errors import InputError
from hybrid_collision.jointspace.dataset import sample_dataset
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.presets import talos_left_shoulder


@pytest.fixture(scope="module")
def talos():
    return hc.load_robot("talos")


def test_talos_shoulder_dataset(talos):
    pair = talos_left_shoulder(talos)
    assert pair.name == "torso_2_link:arm_left_2_link+arm_left_3_link"
    assert not pair.periodic.any()  # URDF limits, none spans 2π
    idx = [talos.joint_index(j) for j in pair.joints]
    assert np.array_equal(pair.lower, talos.lower_limits[idx]) and np.array_equal(pair.upper, talos.upper_limits[idx])
    ds = sample_dataset(pair, 6000, 150, seed=0, progress=False)
    assert 0 < ds.in_collision[: ds.n_random].mean() < 0.05  # a small collision zone inside the limits
    oracle = CollisionOracle(pair)
    assert np.all(oracle.in_collision(ds.surface_inside)) and not np.any(oracle.in_collision(ds.surface_outside))
    assert np.all(np.linalg.norm(ds.surface_outside - ds.surface_inside, axis=1) <= 1e-3)
    for arr in (ds.q, ds.surface_inside, ds.surface_outside):
        assert np.all(arr >= pair.lower) and np.all(arr <= pair.upper)


def test_mount_link_always_collides(talos):
    """arm_left_1_link's mesh overlaps the torso everywhere: no surface, a clear error."""
    pair = talos_left_shoulder(talos, bodies_b=["arm_left_1_link"])
    with pytest.raises(InputError, match="always in collision"):
        sample_dataset(pair, 300, 10, progress=False)
