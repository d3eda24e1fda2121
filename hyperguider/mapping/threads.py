"""Splitting a map kernel over threads: the numba kernels release the GIL, so a building's
voxelization and standable pass use every core without numba's parallel threading layers
(whose OpenMP runtime is not fork-safe, and the experiments fork worker processes)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

PARALLEL_MIN_WORK = 4_000_000
"""Below this many cells (or triangle-voxel tests) one thread does it: thread start-up and
the split cost more than they save on a room-sized grid."""

MAX_THREADS = 8


def workers(work: int) -> int:
    """How many threads a job of `work` units gets."""
    if work < PARALLEL_MIN_WORK:
        return 1
    return max(1, min(os.cpu_count() or 1, MAX_THREADS))


def row_chunks(n: int, work: int) -> list[tuple[int, int]]:
    """[start, stop) ranges that cut 0..n into `workers(work)` near-equal parts."""
    k = max(1, min(workers(work), n))
    edges = [round(n * i / k) for i in range(k + 1)]
    return [(a, b) for a, b in zip(edges, edges[1:], strict=False) if b > a] or [(0, n)]


def weighted_chunks(work: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) ranges over the items whose costs are `work`, near-equal in total cost
    (a floor slab is a few huge triangles, furniture many small ones)."""
    work = np.asarray(work, dtype=np.float64).reshape(-1)
    total = float(work.sum())
    k = max(1, min(workers(int(total)), len(work)))
    if k == 1:
        return [(0, len(work))]
    cuts = np.searchsorted(np.cumsum(work), total * np.arange(1, k) / k)
    edges = [0, *sorted({int(c) + 1 for c in cuts if 0 <= c < len(work) - 1}), len(work)]
    return [(a, b) for a, b in zip(edges, edges[1:], strict=False) if b > a]


def in_threads(jobs: Sequence[Callable[[], object]]) -> None:
    """Run the jobs, one per thread (the calling one takes the first), and re-raise the
    first error."""
    if len(jobs) <= 1:
        for job in jobs:
            job()
        return
    with ThreadPoolExecutor(len(jobs) - 1, thread_name_prefix="hyperguider-map") as pool:
        futures = [pool.submit(job) for job in jobs[1:]]
        jobs[0]()
        for f in futures:
            f.result()
