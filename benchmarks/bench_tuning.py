"""Time one evaluation of the lost-range tuning's objective (value + gradient) at the 3-D full-run size.

The rows of table1's full-run [6,48,18,1] row: 469 954 training rows and 100 000 surface samples with two
tangents each (tangent weight > 0). Random weights and rows of those shapes (the cost does not depend on
the values). Baseline in the same run: the whole set as one block (the unblocked passes).

    .venv/bin/python benchmarks/bench_tuning.py [--rows 469954 --surface 100000 --hidden 48,18]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from threadpoolctl import threadpool_limits

from _common import machine, median_seconds
from hybrid_collision.approximators import network
from hybrid_collision.training.lost_range_tuning import LostRangeTuning, _pack, surrogate_objective


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=469_954)
    ap.add_argument("--surface", type=int, default=100_000)
    ap.add_argument("--hidden", default="48,18")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    sizes = (6, *(int(h) for h in args.hidden.split(",")), 1)
    shapes = list(zip(sizes[:-1], sizes[1:]))
    theta = _pack([rng.normal(0, 0.5, s) for s in shapes], [rng.normal(0, 0.3, s[1]) for s in shapes])
    x = rng.normal(size=(args.rows, sizes[0]))
    d = rng.uniform(-0.3, 1.0, args.rows)
    tangents = (rng.normal(size=(args.surface, sizes[0])), rng.normal(size=(args.surface, 2, sizes[0])))
    rows = (shapes, x, np.clip(d, -0.1, 0.5), np.ones(args.rows), d <= 0, (d > 0) & (d < 0.5))
    print(f"machine: {machine()}, numpy {np.__version__}; {args.rows} rows, {args.surface} surface samples x 2 "
          f"tangents, {list(sizes)}")
    default_block = network.BLOCK_ROWS
    with threadpool_limits(1):
        for beta in (0.0, 1.0):
            settings = LostRangeTuning(band=0.5, tangent_weight=beta)
            for label, block, threads in (("one block (baseline)", 10**9, 1), (f"blocks of {default_block}", default_block, 1),
                                          (f"blocks of {default_block}, 2 threads", default_block, 2)):
                network.BLOCK_ROWS = block
                with ThreadPoolExecutor(threads) as pool:
                    sec = median_seconds(lambda: surrogate_objective(theta, *rows, settings, tangents,
                                                                     pool if threads > 1 else None), repeat=5)
                print(f"tangent weight {beta:g}  {label:<32} {sec * 1e3:8.0f} ms per evaluation")
    network.BLOCK_ROWS = default_block


if __name__ == "__main__":
    main()
