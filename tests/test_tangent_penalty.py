"""The tuning's penalty on the fit's slope along the collision surface: tangents, value, gradient, effect."""

import numpy as np
import pytest

from hybrid_collision.approximators import MLPApproximator
import synthetic as syn
from hybrid_collision.training.lost_range_tuning import LostRangeTuning, _pack, surrogate_objective
from hybrid_collision.approximators.network import BLOCK_ROWS
from hybrid_collision.training.tangent_penalty import surface_tangents, tangent_basis, tangent_penalty
from hybrid_collision.errors import InputError


@pytest.mark.parametrize("k", [2, 3, 4])
def test_tangent_basis_is_orthonormal_and_normal_to_the_normal(k):
    rng = np.random.default_rng(k)
    normals = np.vstack([rng.normal(size=(40, k)), np.eye(k), -np.eye(k), 3.0 * np.eye(k)])
    t = tangent_basis(normals)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    assert t.shape == (len(normals), k - 1, k)
    np.testing.assert_allclose(np.einsum("njk,nk->nj", t, unit), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("nik,njk->nij", t, t), np.broadcast_to(np.eye(k - 1), (len(t), k - 1, k - 1)),
                               atol=1e-14)
    with pytest.raises(InputError, match="non-zero"):
        tangent_basis(np.zeros((2, k)))


def test_penalty_is_the_mean_squared_derivative_along_the_tangents():
    """Against central differences of ``predict`` along each tangent (periodic and bounded joints)."""
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-3, 3, 400), rng.uniform(-3, 3, 400), rng.uniform(-1, 1, 400)])
    d = np.sin(q[:, 0]) * 0.3 + np.cos(q[:, 1]) * 0.2 + 0.1 * q[:, 2]
    approx = MLPApproximator((5, 4), periodic=[True, True, False], box=[[-np.pi, np.pi]] * 2 + [[-1, 1]],
                             max_iter=40, tune_iter=0, clip=None, surface_weight=None).fit(q, d)
    s, n = q[:30], rng.normal(size=(30, 3))
    x, u = surface_tangents(approx.features_, s, n)
    value, _, _ = tangent_penalty(approx.weights_, approx.biases_, x, u)
    t = tangent_basis(n)
    h = 1e-6
    slope = (approx.predict(s[:, None, :] + h * t) - approx.predict(s[:, None, :] - h * t)) / (2 * h)
    assert value == pytest.approx(np.mean(slope**2), rel=1e-6)


@pytest.mark.parametrize("sizes", [(4, 6, 1), (4, 5, 3, 1)])
def test_surrogate_gradient_with_the_tangent_term_matches_central_differences(sizes):
    rng = np.random.default_rng(1)
    shapes = list(zip(sizes[:-1], sizes[1:]))
    theta = _pack([rng.normal(0, 0.7, s) for s in shapes], [rng.normal(0, 0.3, s[1]) for s in shapes])
    x = rng.normal(size=(200, sizes[0]))
    d = rng.uniform(-0.2, 0.2, 200)
    n_surface = int(1.5 * BLOCK_ROWS)  # two row blocks, the last one partial
    tangents = (rng.normal(size=(n_surface, sizes[0])), rng.normal(size=(n_surface, 2, sizes[0])))
    settings = LostRangeTuning(softness=0.05, temperature=0.02, band=0.1, depth_weight=5.0, tangent_weight=0.7)
    args = (shapes, x, np.clip(d, -0.1, 0.15), rng.uniform(0.5, 2.0, 200), d <= 0, (d > 0) & (d < 0.1), settings,
            tangents)
    _, grad, _ = surrogate_objective(theta, *args)
    h = 1e-6
    for i in rng.choice(theta.size, 25, replace=False):
        e = np.zeros_like(theta)
        e[i] = h
        numeric = (surrogate_objective(theta + e, *args)[0] - surrogate_objective(theta - e, *args)[0]) / (2 * h)
        assert grad[i] == pytest.approx(numeric, rel=1e-5, abs=1e-9)


def test_tangent_weight_flattens_the_fit_along_held_out_surface_points():
    field = syn.solo_like_2d()
    data = syn.sample_dataset(field, 3000, 600, seed=0)
    held = syn.sample_dataset(field, 500, 600, seed=1)
    options = dict(max_iter=300, tune_iter=300, seed=0)

    def slope_along_surface(approx):
        x, u = surface_tangents(approx.features_, held.surface, held.surface_normal)
        return tangent_penalty(approx.weights_, approx.biases_, x, u)[0]

    plain = MLPApproximator((8,), **options).fit(data.q, data.d)
    flat = MLPApproximator((8,), tune_tangent_weight=1.0, **options).fit(
        data.q, data.d, surface=data.surface, surface_normal=data.surface_normal)
    assert slope_along_surface(flat) < 0.7 * slope_along_surface(plain)


def test_tangent_weight_without_the_surface_is_refused():
    data = syn.sample_dataset(syn.blobs_2d(), 800, 100, seed=0)
    approx = MLPApproximator((4,), max_iter=20, tune_iter=5, tune_tangent_weight=0.1)
    with pytest.raises(InputError, match="surface_normal"):
        approx.fit(data.q, data.d)
    with pytest.raises(InputError, match="both surface and surface_normal"):
        approx.fit(data.q, data.d, surface=data.surface)
    with pytest.raises(InputError, match="tangent_weight ≥ 0"):
        MLPApproximator((4,), tune_tangent_weight=-1.0)
