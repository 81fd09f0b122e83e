"""Running an experiment's trials in worker processes, in order, with a progress callback."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

J = TypeVar("J")
R = TypeVar("R")


def run_jobs(
    fn: Callable[[J], R], jobs: Sequence[J], workers: int = 1, progress: Callable[[int, int], None] | None = None
) -> list[R]:
    """``[fn(j) for j in jobs]``, in ``workers`` spawned processes when > 1 (``fn`` must be a top-level function
    and the jobs picklable); the result, in the jobs' order, does not depend on ``workers``. ``progress(done,
    total)`` is called after each job."""
    out: list[R] = []
    if workers > 1 and len(jobs) > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            for res in pool.map(fn, jobs, chunksize=1):
                out.append(res)
                if progress is not None:
                    progress(len(out), len(jobs))
        return out
    for job in jobs:
        out.append(fn(job))
        if progress is not None:
            progress(len(out), len(jobs))
    return out
