"""Lost-range tuning of the MLP: exact gradient of the surrogate, and it lowers the lost range."""

import numpy as np
import pytest

from hybrid_collision.approximators import MLPApproximator
from hybrid_collision.training import calibrate_offset
import synthetic as syn
from hybrid_collision.training.lost_range_tuning import LostRangeTuning, _pack, surrogate_objective, tune_lost_range
from hybrid_collision.approximators.network import BLOCK_ROWS
from hybrid_collision.training.tangent_penalty import surface_tangents
from hybrid_collision.errors import InputError


@pytest.mark.parametrize("depth_weight, margin", [(0.0, 0.0), (5.0, 0.0), (5.0, 0.03)])
@pytest.mark.parametrize("sizes", [(4, 6, 1), (4, 5, 3, 1)])
def test_surrogate_gradient_matches_central_differences(sizes, depth_weight, margin):
    """On 2.5 row blocks, so the blocked passes (network.BLOCK_ROWS) are covered with a partial last one."""
    rng = np.random.default_rng(0)
    shapes = list(zip(sizes[:-1], sizes[1:]))
    theta = _pack([rng.normal(0, 0.7, s) for s in shapes], [rng.normal(0, 0.3, s[1]) for s in shapes])
    n = int(2.5 * BLOCK_ROWS)
    x = rng.normal(size=(n, sizes[0]))
    d = rng.uniform(-0.2, 0.2, n)
    target = np.clip(d, -0.1, 0.15)
    w = rng.uniform(0.5, 2.0, n)
    settings = LostRangeTuning(weight=2.0, softness=0.05, temperature=0.02, band=0.1, depth_weight=depth_weight,
                               margin=margin)
    colliding, near = d <= 0, (d > 0) & (d < 0.1)
    _, grad, _ = surrogate_objective(theta, shapes, x, target, w, colliding, near, settings)
    h = 1e-6
    for i in rng.choice(theta.size, 25, replace=False):
        e = np.zeros_like(theta)
        e[i] = h
        up = surrogate_objective(theta + e, shapes, x, target, w, colliding, near, settings)[0]
        down = surrogate_objective(theta - e, shapes, x, target, w, colliding, near, settings)[0]
        assert grad[i] == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-9)


def _lost_range(approx, data, grid_q, grid_coll):
    calibrate_offset(approx, data.calibration_points, margin="none")
    pred = approx.predict(grid_q)
    return 100.0 * np.mean(pred[~grid_coll] <= 0.0), int(np.count_nonzero(grid_coll & (pred > 0)))


def test_tuning_lowers_the_lost_range_on_a_known_answer_problem():
    field = syn.solo_like_2d()
    data = syn.sample_dataset(field, 4000, 800, seed=0)
    grid_q = syn.grid(150, 2)
    grid_coll = field.in_collision(grid_q)
    options = dict(max_iter=600, seed=0)
    plain = MLPApproximator((8,), tune_iter=0, **options).fit(data.q, data.d)
    tuned = MLPApproximator((8,), tune_iter=600, **options).fit(data.q, data.d)
    lost_plain, _ = _lost_range(plain, data, grid_q, grid_coll)
    lost_tuned, _ = _lost_range(tuned, data, grid_q, grid_coll)
    assert lost_tuned < 0.8 * lost_plain, (lost_plain, lost_tuned)
    # the fit stays a distance: near the surface it follows dS
    near = np.abs(data.d) < 0.2
    assert np.sqrt(np.mean((tuned.predict_raw(data.q[near]) - data.d[near]) ** 2)) < 0.05


def test_tuning_on_two_threads_gives_the_same_weights_bit_for_bit():
    data = syn.sample_dataset(syn.solo_like_2d(), 3000, 600, seed=0)
    base = MLPApproximator((8,), tune_iter=0, max_iter=100, seed=0).fit(data.q, data.d)
    x, target, d, weights = base.training_set(data.q, data.d)
    settings = LostRangeTuning(iterations=30, tangent_weight=0.5)
    tangents = surface_tangents(base.features_, data.surface, data.surface_normal)
    one, two = (tune_lost_range(base.weights_, base.biases_, x, target, d, weights, settings, tangents=tangents,
                                threads=threads) for threads in (1, 2))
    assert one[2] == two[2] == 30
    for a, b in zip(one[0] + one[1], two[0] + two[1]):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="threads"):
        tune_lost_range(base.weights_, base.biases_, x, target, d, weights, settings, tangents=tangents, threads=0)
    for bad in ([], [settings, {"iterations": 5}]):
        with pytest.raises(InputError, match="non-empty sequence"):
            tune_lost_range(base.weights_, base.biases_, x, target, d, weights, bad, tangents=tangents)


def test_bad_tuning_settings_are_refused():
    with pytest.raises(InputError, match="tune_iter must be an integer ≥ 0"):
        MLPApproximator((4,), tune_iter=-1)
    for bad in ([5, -1], (5, 2.5)):
        with pytest.raises(InputError, match="every tune_iter entry must be an integer ≥ 0"):
            MLPApproximator((4,), tune_iter=bad)
    with pytest.raises(InputError, match="non-empty sequence"):
        MLPApproximator((4,), tune_iter=[])
    assert MLPApproximator((4,), tune_iter=[7]).tune_iter == 7
    for bad in ({"tune_softness": 0.0}, {"tune_temperature": -1.0}, {"tune_band": 0.0},
                {"tune_depth_weight": -1.0}, {"tune_tangent_weight": -1.0}, {"tune_margin": -0.001}):
        with pytest.raises(InputError, match="lost-range tuning"):
            MLPApproximator((4,), **bad)
    # built directly (tuning_sweep's JSON variants): a fractional count or text is named, not truncated
    for bad in (2.5, "100", True):
        with pytest.raises(InputError, match="lost-range tuning iterations must be an integer ≥ 0"):
            LostRangeTuning(iterations=bad)
    with pytest.raises(InputError, match="must be finite numbers"):
        LostRangeTuning(margin="0.008")
    with pytest.raises(InputError, match="must be finite numbers.*band above the largest free distance"):
        MLPApproximator((4,), tune_band=float("inf"))  # refused here, not when the trained model is saved


def test_subsampling_drops_only_saturated_samples_and_keeps_their_weight():
    from hybrid_collision.training.weights import subsample_saturated

    d = np.random.default_rng(1).uniform(-1.0, 1.5, 10_000)
    t = np.clip(d, -0.3, 0.5)
    w = 1.0 / (0.05 + np.abs(d))
    rows, w_kept = subsample_saturated(t, (-0.3, 0.5), w, 5000, seed=0)
    near = (t > -0.3) & (t < 0.5)
    assert len(rows) == 5000 and near[rows].sum() == near.sum()
    assert w_kept.sum() == pytest.approx(w.sum())
    np.testing.assert_array_equal(w_kept[near[rows]], w[rows][near[rows]])
    again, _ = subsample_saturated(t, (-0.3, 0.5), w, 5000, seed=0)
    np.testing.assert_array_equal(rows, again)
    everything, _ = subsample_saturated(t, (-0.3, 0.5), w, 20_000, seed=0)
    assert len(everything) == 10_000


def test_mlp_with_max_samples_trains_on_the_subset():
    field = syn.blobs_2d()
    data = syn.sample_dataset(field, 3000, 300, seed=0)
    a = MLPApproximator((4,), max_iter=50, tune_iter=20, max_samples=1500, seed=0).fit(data.q, data.d)
    b = MLPApproximator((4,), max_iter=50, tune_iter=20, seed=0).fit(data.q, data.d)
    assert not np.array_equal(a.weights_[0], b.weights_[0])
    with pytest.raises(InputError, match="max_samples"):
        MLPApproximator((4,), max_samples=0)


def test_tune_margin_moves_the_tuned_fit():
    """The margin reaches the tuning (a setting silently dropped would give the same weights)."""
    field = syn.solo_like_2d()
    data = syn.sample_dataset(field, 1500, 300, seed=0)
    options = dict(max_iter=100, tune_iter=30, seed=0)
    plain = MLPApproximator((4,), **options).fit(data.q, data.d)
    lifted = MLPApproximator((4,), tune_margin=0.02, **options).fit(data.q, data.d)
    assert lifted.tunings[0].margin == 0.02
    assert not np.array_equal(plain.weights_[0], lifted.weights_[0])
