"""Independent jobs in this process, in local worker processes, or on a Ray cluster, with their
results in the jobs' order whatever the order they finish in.

The benchmarks' cells and points are independent and each carries its own common random numbers
(:func:`benchmarks.cells.episode_seed`), so where they run changes nothing in what they return:
``python -m benchmarks.compare --ray`` writes the same ``results.csv`` as without it.

``ray_address``: ``"local"`` starts a Ray instance on this machine (its workers share this
process's working directory and ``sys.path``, so run from the project's root as every command
is); any other address (``"auto"`` after ``ray start --head``, or ``"ray://host:10001"``)
connects to that cluster and ships the project's directory to it as the jobs' working directory
(:func:`agents.rllib.init_ray`; the packages themselves, ``pip install -e ".[rllib]"``, must be
on every node). A Ray instance this module started is shut down when the jobs are done; one that was
already running is left as it was.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from agents.cli import RAY_LOCAL

__all__ = ["LOCAL", "map_jobs"]

J = TypeVar("J")
R = TypeVar("R")

LOCAL = RAY_LOCAL
"""The ``ray_address`` that starts a Ray instance on this machine."""


def _call(function: Callable[[J], R], initializer: Callable[[], None] | None, job: J) -> R:
    if initializer is not None:
        initializer()
    return function(job)


def map_jobs(
    function: Callable[[J], R],
    jobs: Sequence[J],
    *,
    workers: int = 1,
    ray_address: str | None = None,
    initializer: Callable[[], None] | None = None,
    on_done: Callable[[int], None] | None = None,
) -> list[R]:
    """``[function(job) for job in jobs]``, computed in parallel.

    :param function: a module-level function (it is pickled by reference).
    :param jobs: its arguments, one per job (picklable).
    :param workers: local processes when ``ray_address`` is None (1: in this process).
    :param ray_address: None (local processes), :data:`LOCAL` or a Ray cluster's address.
    :param initializer: run in each worker before its jobs (for Ray: before each job).
    :param on_done: called with a job's index as it finishes (a progress bar's update).
    """
    jobs = list(jobs)
    done = on_done or (lambda index: None)
    if ray_address is not None:
        return _on_ray(function, jobs, ray_address, initializer, done)
    if workers <= 1:
        if initializer is not None:
            initializer()
        results = []
        for index, job in enumerate(jobs):
            results.append(function(job))
            done(index)
        return results
    from concurrent.futures import ProcessPoolExecutor

    results = []
    with ProcessPoolExecutor(max_workers=workers, initializer=initializer) as pool:
        for index, result in enumerate(pool.map(function, jobs)):
            results.append(result)
            done(index)
    return results


def _on_ray(
    function: Callable[[J], R],
    jobs: list[J],
    address: str,
    initializer: Callable[[], None] | None,
    done: Callable[[int], None],
) -> list[R]:
    import ray

    from agents.rllib import init_ray

    started = init_ray(address)
    try:
        remote = ray.remote(num_cpus=1)(_call)
        refs = [remote.remote(function, initializer, job) for job in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(refs)
        pending = list(refs)
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            for ref in finished:
                results[index[ref]] = ray.get(ref)
                done(index[ref])
        return results
    finally:
        if started:
            ray.shutdown()
