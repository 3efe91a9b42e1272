"""The lost-range tuning with JAX's gradients instead of numpy's, end to end on a real dataset (issue 24):
the same L-BFGS (SciPy), the same objective, its value and gradient from ``jax.value_and_grad`` under
``jax.jit`` in float64 or float32; then the usual calibration (search with the exact oracle) and the
held-out grid. Needs ``pip install jax`` (not a dependency of the package).

    .venv/bin/hybrid-collision sample solo12_paper --pair base_link:FL_UPPER_LEG --random 20000 \\
        --surface 4000 --grid 200 -o /tmp/ds2d.npz
    for m in numpy float64 float32; do
        .venv/bin/python benchmarks/trainer_backends_tuning.py /tmp/ds2d.npz --hidden 48 18 --passes $m
    done

Each run trains the default recipe (sklearn's squared-error fit, then 2000 tuning iterations) with seed 0
and prints the lost range, the false negatives, the offset and the seconds spent in the tuning. The
objective here has the squared error, the soft count and the depth hinge (not the tangent penalty:
recipes with ``tune_tangent_weight`` > 0 are refused).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import hybrid_collision.training.lost_range_tuning as tuning
import hybrid_collision.approximators.mlp as mlp
from hybrid_collision.learning import train_file
from trainer_backends import jax_surrogate


def jax_objective(dtype_name: str):
    """A drop-in for ``surrogate_objective`` (same arguments and returns): ``trainer_backends.jax_surrogate``,
    compiled once per problem."""
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    dtype = jnp.float32 if dtype_name == "float32" else jnp.float64
    compiled = {}

    def objective(theta, shapes, x, target, sample_weight, colliding, near, settings, tangents=None, pool=None):
        if settings.tangent_weight:
            raise SystemExit("this benchmark's objective has no tangent penalty: use a recipe without it")
        key = (id(x), id(near), settings)
        if key not in compiled:
            compiled[key] = jax_surrogate(shapes, x, target, sample_weight, colliding, near, settings, dtype)
        (total, lost), grad = compiled[key](jnp.asarray(theta, dtype))
        return float(total), np.asarray(grad, dtype=np.float64), float(lost)

    return objective


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--hidden", type=int, nargs="+", default=[8])
    parser.add_argument("--passes", choices=["numpy", "float64", "float32"], default="numpy")
    parser.add_argument("--out", type=Path, default=Path("/tmp/trainer_backends_tuning.npz"))
    args = parser.parse_args()
    if args.passes != "numpy":
        tuning.surrogate_objective = jax_objective(args.passes)
    spent = [0.0]
    tune = tuning.tune_lost_range

    def timed(*a, **k):
        start = time.perf_counter()
        out = tune(*a, **k)
        spent[0] += time.perf_counter() - start
        return out

    mlp.tune_lost_range = timed
    start = time.perf_counter()
    res = train_file(args.dataset, "mlp", {"hidden": args.hidden}, seed=0, out_path=args.out, progress=False)
    print(f"{args.passes} [{','.join(map(str, args.hidden))}]: lost range {res['lost_range_pct']:.3f} %, "
          f"false negatives {res['false_negatives']}, offset {res['offset']:.5f}, tuning {spent[0]:.1f} s "
          f"(jit compile included), train {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
