"""Time one training pass (value and gradient over every row) of the tanh MLP: today's numpy passes
against JAX's jit-compiled automatic differentiation (issue 24: pick the trainer's backend by
measurement). Needs ``pip install jax`` (not a dependency of the package).

    .venv/bin/python benchmarks/trainer_backends.py --rows 50000 --hidden 48 18
    .venv/bin/python benchmarks/trainer_backends.py --rows 50000 --hidden 18

Passes timed, on the same random rows and weights, in one run, one BLAS thread for numpy:
* ``numpy surrogate``: :func:`~hybrid_collision.training.lost_range_tuning.surrogate_objective`
  (squared error + soft lost-range count), the tuning's pass;
* ``sklearn iteration``: one L-BFGS iteration of ``MLPRegressor`` (squared error), the first fit's;
* ``jax float64`` / ``jax float32``: the surrogate's value and gradient by ``jax.value_and_grad``
  under ``jax.jit`` (float64 checked against numpy to 1e-10).
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
from threadpoolctl import threadpool_limits

from hybrid_collision.training.lost_range_tuning import LostRangeTuning, _pack, surrogate_objective


def _timed(fn, repeats: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def jax_surrogate(shapes, x, target, weight, colliding, near, settings: LostRangeTuning, dtype):
    """The surrogate J(θ) of lost_range_tuning written in jax.numpy (squared error, soft count, depth hinge; no
    tangent penalty), jit-compiled with its gradient: θ → ((J, soft lost fraction), ∂J/∂θ)."""
    import jax
    import jax.numpy as jnp

    xj, tj, wj = (jnp.asarray(a, dtype) for a in (x, target, weight))
    coll, band = jnp.asarray(colliding), jnp.asarray(near)
    n, n_free = len(x), max(int(np.count_nonzero(~colliding)), 1)

    def objective(theta):
        h, i = xj, 0
        for layer, (n_in, n_out) in enumerate(shapes):
            w = theta[i : i + n_in * n_out].reshape(n_in, n_out)
            i += n_in * n_out
            h = h @ w + theta[i : i + n_out]
            i += n_out
            if layer < len(shapes) - 1:
                h = jnp.tanh(h)
        f = h[:, 0]
        loss = jnp.sum(wj * (f - tj) ** 2) / n
        tau = settings.temperature * jax.scipy.special.logsumexp(jnp.where(coll, f / settings.temperature, -jnp.inf))
        z = (tau + settings.margin - f) / settings.softness
        lost = jnp.sum(jnp.where(band, jax.nn.sigmoid(z), 0.0)) / n_free
        depth = settings.softness * jnp.sum(jnp.where(band, jnp.logaddexp(0.0, z), 0.0)) / n_free
        return loss + settings.weight * lost + settings.depth_weight * depth, lost

    return jax.jit(jax.value_and_grad(objective, has_aux=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=50_000)
    parser.add_argument("--hidden", type=int, nargs="+", default=[48, 18])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    rng = np.random.default_rng(0)
    sizes = [6, *args.hidden, 1]
    shapes = list(zip(sizes[:-1], sizes[1:]))
    x = rng.uniform(-1.0, 1.0, (args.rows, sizes[0]))
    d = rng.normal(0.1, 0.2, args.rows)
    target, weight = np.clip(d, -0.3, 0.5), rng.uniform(0.5, 2.0, args.rows)
    colliding = d <= 0.0
    near = ~colliding & (d < 0.1)
    theta = _pack([rng.normal(0, 0.3, s) for s in shapes], [rng.normal(0, 0.1, s[1]) for s in shapes])
    settings = LostRangeTuning()

    with threadpool_limits(1):
        def numpy_pass():
            return surrogate_objective(theta, shapes, x, target, weight, colliding, near, settings)

        t_numpy = _timed(numpy_pass, args.repeats)
        value, grad, _ = numpy_pass()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            reg = MLPRegressor(hidden_layer_sizes=tuple(args.hidden), activation="tanh", solver="lbfgs", max_iter=100,
                               tol=0.0, max_fun=10**9, random_state=0)
            start = time.perf_counter()
            reg.fit(x, target, sample_weight=weight)
            t_sklearn = (time.perf_counter() - start) / reg.n_iter_
    print(f"{platform.processor() or platform.machine()}, {args.rows} rows, [{','.join(map(str, sizes))}]")
    print(f"numpy surrogate pass    {1e3 * t_numpy:8.2f} ms")
    print(f"sklearn L-BFGS iteration {1e3 * t_sklearn:7.2f} ms")
    import jax.numpy as jnp

    for dtype in (jnp.float64, jnp.float32):
        fn = jax_surrogate(shapes, x, target, weight, colliding, near, settings, dtype)
        th = jnp.asarray(theta, dtype)
        (v, _), g = fn(th)
        if dtype == jnp.float64:
            assert abs(float(v) - value) <= 1e-10 and np.allclose(np.asarray(g), grad, rtol=1e-8, atol=1e-12)
        t_jax = _timed(lambda: np.asarray(fn(th)[1]), args.repeats)
        print(f"jax {dtype.__name__:8s} pass       {1e3 * t_jax:8.2f} ms   numpy / jax = {t_numpy / t_jax:.2f}, "
              f"sklearn / jax = {t_sklearn / t_jax:.2f}")


if __name__ == "__main__":
    main()
