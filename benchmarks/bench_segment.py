"""Time the batched segment / capsule distance routines (print only).

    .venv/bin/python benchmarks/bench_segment.py
"""

from __future__ import annotations

import numpy as np

from hybrid_collision.capsules import capsule_distance, closest_parameters, segment_closest_points
from hybrid_collision.codegen.bench import median_seconds
from hybrid_collision.codegen.timing import machine_name


def main(seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    print(f"machine: {machine_name()}, numpy {np.__version__}")
    for batch in (1, 10_000):
        a0, a1, b0, b1 = (rng.uniform(-0.2, 0.2, (batch, 3)) for _ in range(4))
        ra = rng.uniform(0, 0.05, batch)
        rb = rng.uniform(0, 0.05, batch)
        number = 2000 if batch == 1 else 20
        rows = {
            "closest_parameters (kernel, no checks)": lambda: closest_parameters(a0, a1, b0, b1),
            "segment_closest_points": lambda: segment_closest_points(a0, a1, b0, b1),
            "capsule_distance": lambda: capsule_distance(a0, a1, ra, b0, b1, rb),
        }
        for name, fn in rows.items():
            sec = median_seconds(fn, number=number)
            print(f"batch {batch:>6}  {name:<40} {sec * 1e6:10.1f} µs/call  {sec / batch * 1e9:10.1f} ns/pair")


if __name__ == "__main__":
    main()
