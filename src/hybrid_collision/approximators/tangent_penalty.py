"""How much a tanh MLP varies *along* the collision surface, and its gradient in the weights.

The calibration's offset is the maximum of the fit f over the collision surface S (paper §V-A; the
search of :mod:`~hybrid_collision.approximators.calibration`), not over its samples. A fit tuned
long on the lost range learns to sit low at the surface samples and rises between them, so the
search lands far above the samples' maximum. The true dS is constant (zero) on S: its derivative
along every tangent of S is zero. This module measures the squared tangential derivative at the
surface samples,

    P(θ) = mean_{s, t} (∂f/∂q(s) · t)²,    t ∈ an orthonormal basis of the tangent space at s,

by forward-mode differentiation through the network (the direction ∂x/∂q · t in feature space),
and its gradient in θ by the adjoint of that forward pass. Weighted by ``tangent_weight`` it joins
the lost-range surrogate (:mod:`~hybrid_collision.approximators.lost_range_tuning`).
"""

from __future__ import annotations

import numpy as np

from hybrid_collision.approximators.features import FeatureMap
from hybrid_collision.errors import InputError


def tangent_basis(normal: np.ndarray) -> np.ndarray:
    """(N, k−1, k) orthonormal tangents to the normals (N, k): the other columns of the
    Householder reflection that maps the first axis onto each normal."""
    norm = np.linalg.norm(normal, axis=-1, keepdims=True)
    if normal.ndim != 2 or not np.all(norm > 0):
        raise InputError("surface normals must be an (N, k) array of non-zero vectors")
    n = normal / norm
    k = n.shape[1]
    v = n.copy()
    v[:, 0] += np.where(n[:, 0] >= 0.0, 1.0, -1.0)  # v = n + sign(n₀) e₀: never near zero
    h = np.eye(k) - 2.0 * v[:, :, None] * v[:, None, :] / np.sum(v * v, axis=-1)[:, None, None]
    return np.swapaxes(h[:, :, 1:], 1, 2)


def surface_tangents(features: FeatureMap, surface: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feature rows x (N·(k−1), m) and feature-space directions u = ∂x/∂q · t of every tangent t
    of every surface sample (the inputs of :func:`tangent_penalty`)."""
    if surface.shape != normal.shape:
        raise InputError(f"surface {surface.shape} and surface_normal {normal.shape} must have the same shape")
    tangents = tangent_basis(normal)
    u = np.einsum("nmk,njk->njm", features.jacobian(surface), tangents)
    x = np.broadcast_to(features.transform(surface)[:, None, :], u.shape)
    return x.reshape(-1, x.shape[-1]), u.reshape(-1, u.shape[-1])


def tangent_penalty(
    weights: list[np.ndarray], biases: list[np.ndarray], x: np.ndarray, u: np.ndarray
) -> tuple[float, list[np.ndarray], list[np.ndarray]]:
    """P = mean (D_u f(x))² (module doc) and ∂P/∂W, ∂P/∂b per layer."""
    hs, dhs, das = [x], [u], []
    h, dh = x, u
    for w, b in zip(weights[:-1], biases[:-1]):
        da = dh @ w
        h = np.tanh(h @ w + b)
        dh = (1.0 - h * h) * da
        hs.append(h)
        dhs.append(dh)
        das.append(da)
    df = (dh @ weights[-1])[:, 0]
    m = len(df)
    # adjoints of each layer's pre-activation a and of its directional derivative ȧ
    g_da = (2.0 / m * df)[:, None]
    g_a = np.zeros_like(g_da)
    grad_w: list[np.ndarray] = []
    grad_b: list[np.ndarray] = []
    for layer in range(len(weights) - 1, -1, -1):
        grad_b.append(g_a.sum(axis=0))
        grad_w.append(hs[layer].T @ g_a + dhs[layer].T @ g_da)
        if layer:
            g_h, g_dh = g_a @ weights[layer].T, g_da @ weights[layer].T
            h = hs[layer]
            slope = 1.0 - h * h
            g_da = g_dh * slope
            g_a = (g_h - 2.0 * g_dh * das[layer - 1] * h) * slope
    return float(df @ df) / m, grad_w[::-1], grad_b[::-1]
