"""How much a tanh MLP varies *along* the collision surface, and its gradient in the weights.

The calibration's offset is the maximum of the fit f over the collision surface S (paper §V-A; the
search of :mod:`~hybrid_collision.training.calibration`), not over its samples. A fit tuned
long on the lost range learns to sit low at the surface samples and rises between them, so the
search lands far above the samples' maximum. The true dS is constant (zero) on S: its derivative
along every tangent of S is zero. This module measures the squared tangential derivative at the
surface samples,

    P(θ) = mean_{s, t} (∂f/∂q(s) · t)²,    t ∈ an orthonormal basis of the tangent space at s,

by forward-mode differentiation through the network (the direction ∂x/∂q · t in feature space),
and its gradient in θ by the adjoint of that forward pass. Weighted by ``tangent_weight`` it joins
the lost-range surrogate (:mod:`~hybrid_collision.training.lost_range_tuning`).
"""

from __future__ import annotations

from concurrent.futures import Executor

import numpy as np

from hybrid_collision.approximators.features import FeatureMap
from hybrid_collision.approximators.network import map_blocks, sum_in_order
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
    """Feature rows x (N, m) of the surface samples and the feature-space directions u = ∂x/∂q · t
    (N, k−1, m) of every tangent t of each (the inputs of :func:`tangent_penalty`)."""
    if surface.shape != normal.shape:
        raise InputError(f"surface {surface.shape} and surface_normal {normal.shape} must have the same shape")
    tangents = tangent_basis(normal)
    u = np.einsum("nmk,njk->njm", features.jacobian(surface), tangents)
    return features.transform(surface), u


def tangent_penalty(
    weights: list[np.ndarray], biases: list[np.ndarray], x: np.ndarray, u: np.ndarray, pool: Executor | None = None
) -> tuple[float, list[np.ndarray], list[np.ndarray]]:
    """P = mean (D_u f(x))² over the rows x (N, m) and their directions u (N, j, m) (module doc),
    and ∂P/∂W, ∂P/∂b per layer, summed over blocks of rows (on the threads of ``pool`` if given)."""
    scale = 1.0 / (u.shape[0] * u.shape[1])
    n_layers = len(weights)

    def block(rows: slice) -> list[np.ndarray]:
        value, grad_w, grad_b = _penalty_block(weights, biases, x[rows], u[rows], scale)
        return [np.array(value), *grad_w, *grad_b]

    parts = sum_in_order(map_blocks(block, len(x), pool))
    return float(parts[0]), parts[1 : 1 + n_layers], parts[1 + n_layers :]


def _penalty_block(weights, biases, x, u, scale: float) -> tuple[float, list[np.ndarray], list[np.ndarray]]:
    """``scale`` · Σ (D_u f)² over one block and its gradient: the network's values once per row,
    its directional derivatives once per direction, then the adjoint of both."""
    n_rows, n_dir, _ = u.shape

    def flat(a: np.ndarray) -> np.ndarray:  # (N, j, n) -> (N·j, n) for one matrix product
        return a.reshape(n_rows * n_dir, a.shape[-1])

    hs, dhs, das = [x], [u], []
    h, dh = x, u
    for w, b in zip(weights[:-1], biases[:-1]):
        da = (flat(dh) @ w).reshape(n_rows, n_dir, -1)
        h = np.tanh(h @ w + b)
        dh = (1.0 - h * h)[:, None, :] * da
        hs.append(h)
        dhs.append(dh)
        das.append(da)
    df = flat(dh) @ weights[-1]  # (N·j, 1)
    # adjoints of each layer's pre-activation a (per row) and of its directional derivatives ȧ (per direction)
    g_da = 2.0 * scale * df
    g_a = np.zeros((n_rows, 1))
    grad_w: list[np.ndarray] = []
    grad_b: list[np.ndarray] = []
    for layer in range(len(weights) - 1, -1, -1):
        grad_b.append(g_a.sum(axis=0))
        grad_w.append(hs[layer].T @ g_a + flat(dhs[layer]).T @ g_da)
        if layer:
            g_h = g_a @ weights[layer].T
            g_dh = (g_da @ weights[layer].T).reshape(n_rows, n_dir, -1)
            h = hs[layer]
            slope = 1.0 - h * h
            g_a = (g_h - 2.0 * h * (g_dh * das[layer - 1]).sum(axis=1)) * slope
            g_da = flat(g_dh * slope[:, None, :])
    return scale * float(df[:, 0] @ df[:, 0]), grad_w[::-1], grad_b[::-1]
