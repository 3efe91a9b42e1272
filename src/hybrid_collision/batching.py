"""Large batches in bounded memory: consecutive chunks written straight into preallocated outputs,
on several threads where the work releases the GIL (compiled kernels called through ctypes)."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

#: Configurations per chunk: large enough to amortise a call, small enough that a chunk's
#: temporaries (an input copy, the numpy path's intermediates) stay a few MB.
CHUNK = 4096
#: Fewest configurations per chunk worth a thread of its own.
MIN_PARALLEL_CHUNK = 256

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _executor() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=available_cores(), thread_name_prefix="hybrid-collision")
        return _pool


def chunk_ranges(n: int, chunk: int = CHUNK) -> list[tuple[int, int]]:
    """``[(0, chunk), (chunk, 2 chunk), ..., (…, n)]``; empty for ``n == 0``."""
    return [(start, min(n, start + chunk)) for start in range(0, n, chunk)]


def run_chunks(n: int, block: Callable[[int, int], int], *, threads: int = 1, chunk: int = CHUNK) -> int:
    """Call ``block(start, stop)`` over the chunks of ``range(n)`` and return the sum of what the
    calls return (e.g. the number of rejected configurations). With ``threads > 1`` and more than
    one chunk, the chunks run on a shared thread pool (each block must write only its own rows)."""
    if threads > 1:
        chunk = min(chunk, max(MIN_PARALLEL_CHUNK, -(-n // threads)))  # equal shares for every thread
    ranges = chunk_ranges(n, chunk)
    if threads <= 1 or len(ranges) <= 1:
        return sum(block(start, stop) for start, stop in ranges)
    workers = min(threads, len(ranges))
    groups = [ranges[k::workers] for k in range(workers)]  # one task per worker, chunks interleaved

    def run(group: list[tuple[int, int]]) -> int:
        return sum(block(start, stop) for start, stop in group)

    return sum(f.result() for f in [_executor().submit(run, g) for g in groups])
