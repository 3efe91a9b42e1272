"""The paper's stand experiments (§V-B) with the built-in Solo12 model: without the safety layer
the motions collide (exact meshes), with it they never do, and tracking away from the collision
zone is not degraded.

Default runs are one period (1.5 s) of each motion; the two-period runs are marked slow.
The tracking tolerance: with safety, the RMSE outside the collision zone may exceed the one
without safety by at most 10 % + 1 mrad.
"""

import json
import os

import numpy as np
import pytest

from hybrid_collision.model import load_model
from hybrid_collision.simulation import make_reference, simulate
from hybrid_collision.simulation.figures import plot_fig8, plot_fig9, plot_simulation

MOTION_PAIRS = {"crossing-feet": "FL_LOWER_LEG:FR_LOWER_LEG", "shoulder": "base_link:FL_UPPER_LEG"}

#: Tracking outside the collision zone with safety may be worse than without by at most
#: 10 % + 1 mrad (joint-space RMSE, moving legs).
TRACKING_RTOL, TRACKING_ATOL = 0.10, 1e-3


@pytest.fixture(scope="module")
def model():
    """The shipped built-in model; HC_SOLO12_MODEL=path runs these tests on another model file."""
    return load_model(os.environ.get("HC_SOLO12_MODEL", "solo12"))


@pytest.fixture(scope="module")
def runs(model):
    out = {}
    for motion in MOTION_PAIRS:
        reference = make_reference(model.robot.model, motion, duration=1.5)
        out[motion, False] = simulate(model, motion, safety=False, reference=reference, mesh_distances=False)
        out[motion, True] = simulate(model, motion, safety=True, reference=reference)
    return out


@pytest.mark.parametrize("motion", MOTION_PAIRS)
def test_without_safety_the_meshes_collide(runs, motion):
    res = runs[motion, False]
    assert res.collision_steps > 100
    assert MOTION_PAIRS[motion] in res.collided_bodies
    assert res.max_safety_torque == 0.0
    assert res.series.in_collision.sum() == res.collision_steps


@pytest.mark.parametrize("motion", MOTION_PAIRS)
def test_with_safety_no_step_in_mesh_collision(runs, motion):
    res = runs[motion, True]
    assert res.collision_steps == 0 and res.collided_pairs == {}
    assert res.min_mesh_distance > 0.0
    assert res.max_safety_torque > 0.1
    assert res.extras["active_steps"][MOTION_PAIRS[motion]] > 100  # the layer really acted
    # the pair the motion drives into collision kept a positive model distance
    assert res.min_model_distance[MOTION_PAIRS[motion]] > 0.0
    assert np.all(np.abs(res.series.torque) <= 2.7 + 1e-12)


def test_crossing_feet_lower_legs_keep_clear(runs):
    by_pair = runs["crossing-feet", True].extras["min_mesh_distance_by_pair"]
    assert by_pair["FL_LOWER_LEG_0:FR_LOWER_LEG_0"] > 0.005
    assert by_pair["FL_FOOT_0:FR_FOOT_0"] > 0.005


@pytest.mark.parametrize("motion", MOTION_PAIRS)
def test_tracking_outside_the_collision_zone_not_degraded(runs, motion):
    free, safe = runs[motion, False], runs[motion, True]
    np.testing.assert_array_equal(free.series.tracking_mask, safe.series.tracking_mask)
    assert safe.extras["tracking_steps"] > 0.15 * safe.steps
    assert safe.tracking_rmse <= (1 + TRACKING_RTOL) * free.tracking_rmse + TRACKING_ATOL
    # ... while inside the zone the safety layer does pull the legs off the reference
    assert safe.extras["tracking_rmse_all_steps"] > 2 * free.extras["tracking_rmse_all_steps"]


def test_tracking_rmse_definition(runs):
    res = runs["shoulder", True]
    s = res.series
    err = (s.q - s.q_ref)[s.tracking_mask][:, s.moving_joints]
    assert res.tracking_rmse == pytest.approx(np.sqrt(np.mean(err**2)))
    assert list(s.moving_joints) == [0, 1, 2]
    # scored steps: reference outside every activation zone for the previous 0.2 s
    free = np.all(s.reference_distances >= s.d0, axis=1)
    i = np.flatnonzero(s.tracking_mask)
    assert all(free[j - 200 : j + 1].all() for j in i)


def test_summary_json(runs):
    res = runs["crossing-feet", True]
    data = json.loads(res.to_json())
    for key in ("motion", "safety", "steps", "collision_steps", "min_mesh_distance", "max_safety_torque",
                "tracking_rmse"):
        assert key in data
    assert data["motion"] == "crossing-feet" and data["safety"] is True and data["steps"] == 1501
    assert set(data["min_model_distance"]) == set(res.series.pair_names)

    def no_lists_of_lists(x):
        if isinstance(x, dict):
            return all(no_lists_of_lists(v) for v in x.values())
        if isinstance(x, list):
            return all(not isinstance(v, (list, dict)) for v in x)
        return True

    assert no_lists_of_lists(data)  # no arrays in the summary
    free = json.loads(runs["crossing-feet", False].to_json())
    assert free["min_mesh_distance"] is None  # not computed in that run (mesh_distances=False)


def test_figures(runs, tmp_path):
    pairs = [(runs[m, True], runs[m, False]) for m in MOTION_PAIRS]
    paths = [
        plot_fig8(pairs, tmp_path / "fig8.png"),
        plot_fig9(runs["crossing-feet", True], tmp_path / "fig9.png", baseline=runs["crossing-feet", False]),
        plot_simulation(runs["shoulder", True], tmp_path / "sim.png", baseline=runs["shoulder", False]),
        plot_simulation(runs["shoulder", False], tmp_path / "sim.pdf"),
    ]
    for p in paths:
        assert p.exists() and p.stat().st_size > 10_000
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_seed_same_run(model):
    a = simulate(model, "shoulder", duration=0.05, seed=3, initial_noise=0.01)
    b = simulate(model, "shoulder", duration=0.05, seed=3, initial_noise=0.01)
    c = simulate(model, "shoulder", duration=0.05, seed=4, initial_noise=0.01)
    assert a.series.q.tobytes() == b.series.q.tobytes()
    assert a.series.q.tobytes() != c.series.q.tobytes()


@pytest.mark.slow
@pytest.mark.parametrize("motion", MOTION_PAIRS)
def test_two_periods(model, motion):
    reference = make_reference(model.robot.model, motion)
    free = simulate(model, motion, safety=False, reference=reference)
    safe = simulate(model, motion, safety=True, reference=reference)
    assert free.collision_steps > 200 and free.min_mesh_distance == 0.0
    assert safe.collision_steps == 0 and safe.min_mesh_distance > 0.0
    assert safe.tracking_rmse <= (1 + TRACKING_RTOL) * free.tracking_rmse + TRACKING_ATOL
