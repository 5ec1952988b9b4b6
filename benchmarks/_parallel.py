"""Benchmark jobs on local worker processes, results in job order.

:func:`parallel_map` is ``[fn(job) for job in jobs]`` on ``workers`` processes (in this
process when ``workers == 1``). The workers are forked from a ``forkserver`` that has
imported ``preload`` once, so that each job does not pay for importing MuJoCo, Pinocchio and
the robot modules again, and they end with this process
(:func:`gains_gym.worker_pool.worker_pool`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["parallel_map"]


def parallel_map(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    *,
    workers: int,
    preload: Sequence[str] = (),
    done: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """``[fn(job) for job in jobs]`` on ``workers`` local processes.

    Args:
        fn: a picklable function of one job (module level).
        jobs: the jobs, each picklable.
        workers: processes; 1 runs every job in this process.
        preload: modules the forkserver imports before it forks the workers.
        done: ``done(k, result)`` is called as each job ``k`` finishes (in finishing order).

    Returns:
        The results in job order.
    """
    results: list[Any] = [None] * len(jobs)
    if workers <= 1 or len(jobs) <= 1:
        for k, job in enumerate(jobs):
            results[k] = fn(job)
            if done is not None:
                done(k, results[k])
        return results
    from concurrent.futures import as_completed

    from gains_gym.worker_pool import worker_pool

    with worker_pool(min(workers, len(jobs)), preload) as pool:
        futures = {pool.submit(fn, job): k for k, job in enumerate(jobs)}
        for future in as_completed(futures):
            k = futures[future]
            results[k] = future.result()
            if done is not None:
                done(k, results[k])
    return results
