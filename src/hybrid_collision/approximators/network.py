"""The tanh MLP's forward pass, and the cache-sized blocks of rows the training passes walk through."""

from __future__ import annotations

from concurrent.futures import Executor
from typing import Callable, TypeVar

import numpy as np

T = TypeVar("T")

#: rows per block of the network passes: a block's activations stay in the CPU cache (on 470k rows
#: and [6,48,18,1] one unblocked pass allocates ~0.2 GB per layer)
BLOCK_ROWS = 1024


def row_blocks(n: int, size: int | None = None) -> list[slice]:
    """Consecutive slices of at most ``size`` rows (default :data:`BLOCK_ROWS`) covering ``range(n)``."""
    size = BLOCK_ROWS if size is None else size
    return [slice(i, min(i + size, n)) for i in range(0, max(n, 1), size)]


def mlp_forward(x: np.ndarray, weights: list[np.ndarray], biases: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The tanh MLP's output on the feature rows x and the inputs of its layers [x, h₁, …]."""
    acts = [x]
    h = x
    for w, b in zip(weights[:-1], biases[:-1]):
        h = np.tanh(h @ w + b)
        acts.append(h)
    return (h @ weights[-1] + biases[-1])[:, 0], acts


def map_blocks(fn: Callable[[slice], T], n: int, pool: Executor | None = None) -> list[T]:
    """``fn`` of every block of ``range(n)``, in block order, on the threads of ``pool`` if given
    (numpy releases the GIL in the products and tanh). Callers sum the results in this order, so
    the sums do not depend on the number of threads."""
    blocks = row_blocks(n)
    return list(map(fn, blocks) if pool is None else pool.map(fn, blocks))


def sum_in_order(parts: list[list[np.ndarray]]) -> list[np.ndarray]:
    """Element-wise sums of equally shaped lists of arrays, added in list order."""
    total = [a.copy() for a in parts[0]]
    for part in parts[1:]:
        for t, a in zip(total, part):
            t += a
    return total
