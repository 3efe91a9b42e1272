"""Fine-tuning a fitted tanh MLP on a smooth surrogate of the lost range of motion.

After calibration (paper §V-A) the model loses the free configurations whose prediction is at or
below the offset, the largest prediction over the colliding set. A squared-error fit does not aim
at that number; this module minimises it directly, kept smooth so L-BFGS can follow its gradient:

    J(θ) = mean_i w_i (f_i − t_i)²  +  (1 / N_free) Σ_{j free, d_j < band} [λ σ(z_j) + μ s log(1 + e^{z_j})]
    z_j  = (τ + m − f_j) / s,    τ = T · log Σ_{c colliding} exp(f_c / T)   (soft maximum ≥ max_c f_c)

t = the clipped training target, w = the surface weights, σ the logistic function. The first term
keeps f a faithful distance (the controller uses its value and gradient); the λ term counts, softly
(width ``s`` rad), the free samples the calibration shift would swallow. Its gradient vanishes on a
free sample far below τ, so a small free pocket the fit has filled in (a notch of the mesh) stays
lost: the μ term, a soft hinge on the depth τ − f_j, keeps pulling such samples up. With β > 0 the
objective adds β · mean (∂f/∂t)² over the surface samples and their tangents t
(:mod:`~hybrid_collision.training.tangent_penalty`), which keeps a long tuning from rising
between the surface samples, where the calibration's search would find it. The margin m ≥ 0 raises
the count's threshold above τ: a free sample counts as safe only once it clears τ + m. Measured on the Solo12
2-D and 3-D shoulders (``benchmarks/approximator_probe.md``). The calibration afterwards is
unchanged — the tuning only moves the fit, it proves nothing.
"""

from __future__ import annotations

from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit, logsumexp

from hybrid_collision.approximators.network import map_blocks, mlp_forward, sum_in_order
from hybrid_collision.training.tangent_penalty import tangent_penalty
from hybrid_collision.errors import InputError
from hybrid_collision.validation import int_at_least, is_finite_real, positive_int


@dataclass(frozen=True)
class LostRangeTuning:
    """Settings of :func:`tune_lost_range` (radians for the joint-space distance)."""

    # One table for the tuning's settings: the MLP's ``tune_*`` parameters and the ``--tune-*`` flags of
    # ``hybrid-collision train`` are made from these fields and their help.
    iterations: int = field(default=2000, metadata={"help": "L-BFGS iterations of the lost-range tuning after the "
                                                           "fit (0 = off; several: restarted runs one after the "
                                                           "other, e.g. 8000 2000)"})
    weight: float = field(default=1.0, metadata={"help": "λ: weight of the lost-range count against the squared "
                                                         "error"})
    softness: float = field(default=0.005, metadata={"help": "s: width of the logistic step counting a free sample "
                                                             "as lost (rad)"})
    temperature: float = field(default=0.002, metadata={"help": "T: temperature of the soft maximum over the "
                                                                "colliding samples (rad)"})
    band: float = field(default=0.1, metadata={"help": "free samples with dS below this enter the lost-range terms "
                                                       "(rad; above the largest free dS: every free sample); the "
                                                       "squared error alone holds the rest"})
    depth_weight: float = field(default=0.0, metadata={"help": "μ: weight of the soft hinge on how far a free sample "
                                                               "lies below the soft maximum"})
    tangent_weight: float = field(default=0.0, metadata={"help": "β: weight of the fit's squared slope along the "
                                                                 "collision surface (needs surface samples)"})
    margin: float = field(default=0.0, metadata={"help": "m: height of the lost-sample threshold above the soft "
                                                         "maximum (rad)"})

    def __post_init__(self) -> None:
        int_at_least(self.iterations, "lost-range tuning iterations", 0)
        reals = {k: v for k, v in vars(self).items() if k != "iterations"}
        if not all(is_finite_real(v) for v in reals.values()):  # finite: the model file keeps them as JSON
            raise InputError(f"lost-range tuning settings must be finite numbers, got {reals}; for every free "
                             "sample in the lost-range terms give a band above the largest free distance (e.g. 3 rad)")
        if not (self.weight >= 0 and self.softness > 0 and self.temperature > 0 and self.band > 0
                and self.depth_weight >= 0 and self.tangent_weight >= 0 and self.margin >= 0):
            raise InputError(
                "lost-range tuning needs weight ≥ 0, softness > 0, temperature > 0, band > 0, "
                f"depth_weight ≥ 0, tangent_weight ≥ 0, margin ≥ 0; got {self}"
            )


def soft_maximum(f_colliding: np.ndarray, temperature: float) -> float:
    """τ = T · log Σ exp(f_c / T) over the colliding predictions (module doc): ≥ their maximum."""
    return float(temperature * logsumexp(f_colliding / temperature))


def _pack(weights: list[np.ndarray], biases: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.concatenate([w.ravel(), b.ravel()]) for w, b in zip(weights, biases)])


def _unpack(theta: np.ndarray, shapes: list[tuple[int, int]]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    weights, biases, i = [], [], 0
    for n_in, n_out in shapes:
        weights.append(theta[i : i + n_in * n_out].reshape(n_in, n_out).copy())
        i += n_in * n_out
        biases.append(theta[i : i + n_out].copy())
        i += n_out
    return weights, biases


def surrogate_objective(
    theta: np.ndarray,
    shapes: list[tuple[int, int]],
    x: np.ndarray,
    target: np.ndarray,
    sample_weight: np.ndarray,
    colliding: np.ndarray,
    near: np.ndarray,
    settings: LostRangeTuning,
    tangents: tuple[np.ndarray, np.ndarray] | None = None,
    pool: Executor | None = None,
) -> tuple[float, np.ndarray, float]:
    """J(θ), ∂J/∂θ and the soft lost fraction (module doc) of the MLP with flat parameters θ.

    ``colliding``: the samples with d ≤ 0; ``near``: the free samples in the band; ``tangents``:
    the surface rows and directions of :func:`~hybrid_collision.training.tangent_penalty.surface_tangents`
    (used when ``settings.tangent_weight`` > 0). ``pool``: threads for the blocks of rows (the result
    does not depend on their number).
    """
    weights, biases = _unpack(theta, shapes)
    f = np.concatenate(map_blocks(lambda rows: mlp_forward(x[rows], weights, biases)[0], len(x), pool))
    n = len(f)
    resid = f - target
    loss = float(np.sum(sample_weight * resid * resid) / n)
    g_f = 2.0 * sample_weight * resid / n

    n_free = max(int(np.count_nonzero(~colliding)), 1)
    f_coll = f[colliding]
    tau = soft_maximum(f_coll, settings.temperature)
    z = (tau + settings.margin - f[near]) / settings.softness
    step = expit(z)
    lost = float(step.sum() / n_free)
    depth = float(settings.softness * np.logaddexp(0.0, z).sum() / n_free) if settings.depth_weight else 0.0
    d_near = (settings.weight * step * (1.0 - step) / settings.softness + settings.depth_weight * step) / n_free
    g_f[near] -= d_near
    g_f[colliding] += d_near.sum() * np.exp((f_coll - tau) / settings.temperature)
    loss += settings.weight * lost + settings.depth_weight * depth

    def backward(rows: slice) -> list[np.ndarray]:  # the forward pass again, so a block's activations stay in cache
        acts = mlp_forward(x[rows], weights, biases)[1]
        g = g_f[rows, None]
        grads = []
        for layer in range(len(weights) - 1, -1, -1):
            grads += [g.sum(axis=0), acts[layer].T @ g]
            if layer:
                g = (g @ weights[layer].T) * (1.0 - acts[layer] ** 2)
        return grads

    parts = sum_in_order(map_blocks(backward, len(x), pool))
    grad = _pack(parts[-1::-2], parts[-2::-2])
    if settings.tangent_weight:
        penalty, grad_w, grad_b = tangent_penalty(weights, biases, *tangents, pool=pool)
        loss += settings.tangent_weight * penalty
        grad += settings.tangent_weight * _pack(grad_w, grad_b)
    return loss, grad, lost


def tune_lost_range(
    weights: list[np.ndarray],
    biases: list[np.ndarray],
    x: np.ndarray,
    target: np.ndarray,
    d: np.ndarray,
    sample_weight: np.ndarray | None,
    settings: LostRangeTuning | Sequence[LostRangeTuning],
    callback: Callable[[], None] | None = None,
    tangents: tuple[np.ndarray, np.ndarray] | None = None,
    threads: int = 1,
) -> tuple[list[np.ndarray], list[np.ndarray], int]:
    """L-BFGS on J from the fitted weights (features ``x``, clipped ``target``, signed distances ``d``;
    ``tangents`` as in :func:`surrogate_objective`, required when a ``tangent_weight`` > 0),
    its passes over the rows on ``threads`` threads (the same result for any number). A sequence of
    settings runs one L-BFGS stage each, from the previous stage's weights (a restart clears its memory).

    Returns the tuned weights, biases and the iterations run in all (0 without both labels in ``d``).
    """
    threads = positive_int(threads, "the tuning's threads")
    stages = (settings,) if isinstance(settings, LostRangeTuning) else tuple(settings)
    if not stages or not all(isinstance(stage, LostRangeTuning) for stage in stages):
        raise InputError(f"the tuning needs a LostRangeTuning or a non-empty sequence of them (one per L-BFGS run), "
                         f"got {settings!r}; for no tuning give LostRangeTuning(iterations=0)")
    if tangents is None and any(stage.tangent_weight and stage.iterations for stage in stages):
        raise InputError("the tuning's tangent_weight > 0 needs the surface samples and their normals "
                         "(fit(q, d, surface=..., surface_normal=...)); or set the tangent weight to 0")
    shapes = [w.shape for w in weights]
    sw = np.ones(len(target)) if sample_weight is None else sample_weight / sample_weight.mean()
    colliding = d <= 0.0
    theta, n_total = _pack(weights, biases), 0
    with ThreadPoolExecutor(threads) if threads > 1 else nullcontext() as pool:
        for stage in stages:
            near = ~colliding & (d < stage.band)
            if stage.iterations == 0 or colliding.all() or not near.any():
                continue
            res = minimize(
                lambda th, near, stage: surrogate_objective(th, shapes, x, target, sw, colliding, near, stage,
                                                            tangents, pool)[:2],
                theta,
                args=(near, stage),
                jac=True,
                method="L-BFGS-B",
                options={"maxiter": stage.iterations, "gtol": 1e-12, "ftol": 1e-15},
                callback=None if callback is None else (lambda _: callback()),
            )
            theta, n_total = res.x, n_total + int(res.nit)
    tuned_w, tuned_b = _unpack(theta, shapes)
    return tuned_w, tuned_b, n_total
