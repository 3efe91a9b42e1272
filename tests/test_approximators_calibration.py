"""Conservative calibration (paper §V-A) and the benchmark metrics, on exact problems."""

import math

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.approximators import MLPApproximator, evaluate_metrics
from hybrid_collision.training import calibrate_offset, count_false_negatives, local_spacing, surface_weights
import synthetic as syn
from hybrid_collision.training.calibration import pca_normals, tangent_gaps


@pytest.fixture(scope="module")
def problem2d():
    field = syn.blobs_2d()  # sharp rotated box across the seam + a disk
    ds = syn.sample_dataset(field, 3000, 1500, tolerance=1e-3, seed=5)
    approx = MLPApproximator((10,), max_iter=600, seed=0, refine_rounds=0, tune_iter=300).fit(ds.q, ds.d, sample_weight=surface_weights(ds.d))
    return field, ds, approx


def test_plain_shift_is_the_max_over_the_calibration_set(problem2d):
    field, ds, approx = problem2d
    cal = calibrate_offset(approx, ds.colliding, surface=ds.surface, margin="none")
    pts = np.vstack([ds.colliding, ds.surface])
    assert cal.offset == approx.predict_raw(pts).max() == cal.base_offset
    assert approx.offset == cal.offset
    assert count_false_negatives(approx, pts) == 0
    # one configuration sits exactly on the threshold: predict there is 0, predicted colliding
    assert np.isclose(approx.predict(pts).max(), 0.0, atol=1e-15)


def test_tangent_margin_leaves_no_false_negative_on_dense_truth(problem2d):
    field, ds, approx = problem2d
    cal = calibrate_offset(approx, ds.colliding, d_collide=field.distance(ds.colliding), surface=ds.surface,
                           surface_tolerance=ds.tolerance)
    assert cal.margin_kind == "tangent" and cal.margin > 0
    grid = syn.grid(500, 2)
    exact_surface = field.boundary_points(spacing=5e-4)
    assert count_false_negatives(approx, grid[field.in_collision(grid)]) == 0
    assert count_false_negatives(approx, exact_surface) == 0
    assert count_false_negatives(approx, ds.calibration_points) == 0
    # the plain shift does let exact surface points through: a margin is needed
    plain = calibrate_offset(approx, ds.colliding, surface=ds.surface, margin="none", apply=False)
    assert np.count_nonzero(approx.predict_raw(exact_surface) > plain.offset) > 0


def test_search_with_the_oracle_finds_the_supremum(problem2d):
    field, ds, approx = problem2d
    exact_surface = field.boundary_points(spacing=5e-4)
    sup = approx.predict_raw(exact_surface).max()
    bound = calibrate_offset(approx, ds.colliding, surface=ds.surface, surface_tolerance=ds.tolerance, apply=False)
    cal = calibrate_offset(approx, ds.colliding, surface=ds.surface, surface_tolerance=ds.tolerance,
                           oracle=field.in_collision, seed=0)
    assert cal.margin_kind == "tangent+search" and 0 < cal.oracle_calls < 100_000
    assert sup <= cal.offset <= sup + 2e-3  # conservative and tight
    assert cal.offset < bound.offset
    assert count_false_negatives(approx, exact_surface) == 0
    grid = syn.grid(500, 2)
    assert count_false_negatives(approx, grid[field.in_collision(grid)]) == 0
    again = calibrate_offset(approx, ds.colliding, surface=ds.surface, surface_tolerance=ds.tolerance,
                             oracle=field.in_collision, seed=0, apply=False)
    assert again.offset == cal.offset  # seeded


def test_zero_false_negatives_in_3d():
    field = syn.blobs_3d()
    ds = syn.sample_dataset(field, 3000, 1500, tolerance=1e-3, seed=6)
    approx = MLPApproximator((12,), max_iter=300, seed=1, refine_rounds=3, tune_iter=500).fit(ds.q, ds.d)
    assert approx.architecture == "[6,12,1]"
    calibrate_offset(approx, ds.colliding, surface=ds.surface, surface_tolerance=ds.tolerance,
                     oracle=field.in_collision)
    grid = syn.grid(48, 3)
    assert count_false_negatives(approx, grid[field.in_collision(grid)]) == 0
    assert count_false_negatives(approx, ds.calibration_points) == 0


def test_local_spacing_on_a_periodic_lattice():
    h = 2 * math.pi / 20
    lattice = syn.grid(20, 2)
    r = local_spacing(lattice, (True, True), [[-math.pi, math.pi]] * 2)  # 4th neighbour in 2-D
    np.testing.assert_allclose(r, h, rtol=1e-9)  # wraps across the seam: no edge effect
    r_bounded = local_spacing(lattice, (False, False), [[-math.pi, math.pi]] * 2, neighbours=4)
    corner = np.all(np.isclose(lattice, -math.pi), axis=1)
    assert np.all(r_bounded[corner] > h * 1.4)  # a corner of a bounded box has 2 neighbours at h
    # coincident points are skipped
    twice = np.vstack([lattice, lattice])
    np.testing.assert_allclose(local_spacing(twice, (True, True), [[-math.pi, math.pi]] * 2, 1), h, rtol=1e-9)


def test_tangent_gaps_see_the_gap_ahead():
    # a chain of samples on a line, dense on the left, then a gap of 0.3: the last sample's gap
    # is the one ahead, not the distance to its dense neighbours behind
    x = np.concatenate([np.linspace(-1.0, 0.0, 101), [0.3]])
    pts = np.stack([x, np.zeros_like(x)], axis=1)
    normal = np.tile([0.0, 1.0], (len(x), 1))
    gaps = tangent_gaps(pts, normal, (False, False), [[-2, 2], [-2, 2]])
    assert gaps[100] == pytest.approx(0.3)
    assert gaps[101] >= 0.3  # the end of the chain: nothing ahead, charged the farthest sample seen
    assert gaps[50] == pytest.approx(0.01)
    # near-duplicates (bisection noise) do not close a gap
    dup = np.vstack([pts, pts[100] + [1e-4, 0.0]])
    gaps = tangent_gaps(dup, np.tile([0.0, 1.0], (len(dup), 1)), (False, False), [[-2, 2], [-2, 2]], tol=1e-3)
    assert gaps[100] == pytest.approx(0.3)


def test_pca_normals_of_a_circle_are_radial():
    t = np.linspace(0, 2 * math.pi, 400, endpoint=False)
    circle = 0.9 * np.stack([np.cos(t), np.sin(t)], axis=1) + [math.pi - 0.3, 0.0]  # across the seam
    n = pca_normals(syn.wrap(circle), (True, True), [[-math.pi, math.pi]] * 2)
    radial = np.stack([np.cos(t), np.sin(t)], axis=1)
    np.testing.assert_allclose(np.abs(np.sum(n * radial, axis=1)), 1.0, atol=1e-4)
    # noisy near-duplicates (±tol/2 along the normal) are ignored with tol given
    rng = np.random.default_rng(0)
    noisy = np.repeat(circle, 4, axis=0) + np.repeat(radial, 4, axis=0) * rng.uniform(-5e-4, 5e-4, (1600, 1))
    n = pca_normals(syn.wrap(noisy), (True, True), [[-math.pi, math.pi]] * 2, tol=1e-3)
    assert np.quantile(np.abs(np.sum(n * np.repeat(radial, 4, axis=0), axis=1)), 0.05) > 0.99


def test_calibration_bad_input(problem2d):
    field, ds, approx = problem2d
    clone = approx.clone()
    with pytest.raises(hc.HybridCollisionError, match="not fitted"):
        calibrate_offset(clone, ds.colliding)
    with pytest.raises(hc.InputError, match="empty"):
        calibrate_offset(approx, np.zeros((0, 2)))
    with pytest.raises(hc.InputError, match="needs the surface"):
        calibrate_offset(approx, ds.colliding, margin="tangent")
    with pytest.raises(hc.InputError, match="margin must be one of"):
        calibrate_offset(approx, ds.colliding, margin="lipschitz-ish")
    for bad in (-1.0, True, float("nan"), "0.01"):
        with pytest.raises(hc.InputError, match="safety must be a finite number"):
            calibrate_offset(approx, ds.colliding, safety=bad)
    with pytest.raises(hc.InputError, match="d_collide"):
        calibrate_offset(approx, ds.colliding, d_collide=np.zeros(3), surface=ds.surface)
    with pytest.raises(hc.InputError, match=r"shape \(\.\.\., 2\)"):
        calibrate_offset(approx, np.zeros((5, 3)))
    with pytest.raises(hc.InputError, match="oracle must be a function"):
        calibrate_offset(approx, ds.colliding, surface=ds.surface, oracle=[1, 2])
    with pytest.raises(hc.ConfigError, match="unknown approximator method"):
        from hybrid_collision.training.pipeline import fit_dataset

        fit_dataset(None, "gaussian-process")
    with pytest.raises(hc.InputError, match="surface_tolerance"):
        calibrate_offset(approx, ds.colliding, surface=ds.surface, surface_tolerance=-1e-3)


def test_metrics_count_what_they_say(problem2d):
    field, ds, approx = problem2d
    calibrate_offset(approx, ds.colliding, surface=ds.surface, surface_tolerance=ds.tolerance,
                     oracle=field.in_collision)
    test = syn.sample_dataset(field, 2000, 200, seed=11)
    grid = syn.grid(120, 2)
    coll = field.in_collision(grid)
    m = evaluate_metrics(approx, test.q, test.d, test.in_collision, grid, coll, timing=False)
    pred = approx.predict(grid)
    assert m.false_negatives == 0 == m.false_negatives_test
    assert m.false_positives == np.count_nonzero(~coll & (pred <= 0))
    assert m.lost_range_pct == pytest.approx(100 * m.false_positives / np.count_nonzero(~coll))
    assert 0 < m.lost_range_pct < 20
    assert m.n_grid_free + m.n_grid_colliding == len(grid)
    assert m.rmse == pytest.approx(np.sqrt(np.mean((approx.predict_raw(test.q) - test.d) ** 2)))
    assert m.offset == approx.offset and m.architecture == "[4,10,1]" and m.n_params == 61
    assert math.isnan(m.us_per_call)
    d = m.to_dict()
    assert {"method", "architecture", "n_params", "rmse", "offset", "false_negatives", "lost_range_pct"} <= set(d)
    # a larger offset loses more range
    approx.offset += 0.05
    worse = evaluate_metrics(approx, test.q, test.d, test.in_collision, grid, coll, timing=False)
    assert worse.lost_range_pct > m.lost_range_pct
    timed = evaluate_metrics(approx, test.q[:10], test.d[:10], test.in_collision[:10], grid, coll)
    assert timed.us_per_call > 0 and timed.us_per_call_gradient > 0
    with pytest.raises(hc.InputError, match="boolean"):
        evaluate_metrics(approx, test.q, test.d, test.in_collision.astype(int), grid, coll)
    with pytest.raises(hc.InputError, match="every grid point"):
        evaluate_metrics(approx, test.q, test.d, test.in_collision, grid, np.ones(len(grid), bool))


def _as_dataset(field, ds, n_grid):
    """A synthetic dataset in the joint-space dataset layout."""
    from types import SimpleNamespace

    axes = [-math.pi + 2 * math.pi * np.arange(n_grid) / n_grid] * field.n_dims
    gq = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=-1)
    shape = (n_grid,) * field.n_dims
    grid = SimpleNamespace(axes=axes, in_collision=field.in_collision(gq).reshape(shape),
                           d=field.distance(gq).reshape(shape))
    meta = {"n_random": ds.n_random, "tolerance": ds.tolerance, "box": [[-math.pi, math.pi]] * field.n_dims,
            "periodic": [True] * field.n_dims}
    return SimpleNamespace(q=ds.q, d=ds.d, in_collision=ds.in_collision, surface=ds.surface,
                           surface_inside=ds.inside, meta=meta, grid=grid)


@pytest.mark.parametrize("method, options", [("mlp", {"hidden": [6], "max_iter": 300}), ("fourier", {"n_coefficients": 47}),
                                              ("svr", {"n_train": 400})])
def test_fit_dataset_pipeline(method, options):
    from hybrid_collision.training.pipeline import fit_dataset

    field = syn.blobs_2d()
    ds = syn.sample_dataset(field, 2000, 400, seed=8)
    dataset = _as_dataset(field, ds, 64)
    result = fit_dataset(dataset, method, options, oracle=field.in_collision, seed=0, timing=False)
    assert result.metrics.false_negatives == 0
    assert result.calibration.margin_kind == "tangent+search"
    summary = result.summary()
    assert {"method", "architecture", "n_params", "rmse", "offset", "false_negatives", "lost_range_pct"} <= set(summary)
    assert summary["method"] == method and summary["offset"] == result.approximator.offset
    # no false negative on exact surface points either
    assert count_false_negatives(result.approximator, field.boundary_points(1e-3)) == 0


def test_thin_is_a_separated_covering():
    from scipy.spatial.distance import cdist

    from hybrid_collision.training.calibration import thin

    pts = np.random.default_rng(4).uniform(-math.pi, math.pi, (800, 2))
    keep = thin(pts, 0.3, (False, False), [[-math.pi, math.pi]] * 2)
    d = cdist(pts[keep], pts[keep])
    np.fill_diagonal(d, np.inf)
    assert d.min() > 0.3  # separated
    assert cdist(pts, pts[keep]).min(axis=1).max() <= 0.3  # covering
    # periodic: points across the seam are neighbours
    seam = np.array([[-math.pi + 0.01, 0.0], [math.pi - 0.01, 0.0]])
    assert len(thin(seam, 0.1, (True, True), [[-math.pi, math.pi]] * 2)) == 1
    assert len(thin(seam, 0.1, (False, False), [[-math.pi, math.pi]] * 2)) == 2
