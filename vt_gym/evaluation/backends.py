"""Where episodes run: in this process, in a local pool of spawned processes, or as Ray tasks.

Every backend runs the same :func:`vt_gym.evaluation.episode.run_episode` on the same jobs and yields results as
they finish; the runner puts them back in order. 'spawn' (not fork) so no PyBullet client or torch thread pool is
inherited from the parent.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import TypeVar

from vt_gym.evaluation.episode import EpisodeJob, EpisodeResult, limit_threads, run_episode

BACKENDS = ("local", "ray")
J = TypeVar("J")
R = TypeVar("R")


def run_jobs(jobs: Sequence[EpisodeJob], *, backend: str = "local", workers: int = 1) -> Iterator[EpisodeResult]:
    """Yield one result per job, in completion order. ``workers=0`` runs in this process (debugging, unpicklables)."""
    check_backend(backend)
    if int(workers) != workers or workers < 0:
        raise ValueError(f"workers must be an integer >= 0, got {workers!r}")
    if backend == "ray":
        yield from _run_ray(jobs, workers)
    elif workers == 0:
        for job in jobs:
            yield run_episode(job)
    else:
        yield from _run_pool(jobs, workers)


def _run_pool(jobs: Sequence[EpisodeJob], workers: int) -> Iterator[EpisodeResult]:
    return run_in_pool(run_episode, jobs, workers)


def run_in_pool(function: Callable[[J], R], jobs: Sequence[J], workers: int) -> Iterator[R]:
    """``function(job)`` for every job in a pool of ``workers`` spawned processes, yielded in completion order
    (``function`` and the jobs must be picklable: a module-level function, plain data)."""
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)) or 1, mp_context=ctx, initializer=limit_threads) as ex:
        pending = {ex.submit(function, job) for job in jobs}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()


def check_backend(backend: str) -> None:
    """Fail before any output is written: an unknown backend, or Ray asked for but not installed."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "ray":
        _import_ray()


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError(
            "backend='ray' needs Ray: pip install 'vt-gym[ray]' (or pip install 'ray[default]'); or use backend='local'"
        ) from None
    return ray


def _ray_episode(job: EpisodeJob) -> EpisodeResult:
    limit_threads()
    return run_episode(job)


def _run_ray(jobs: Sequence[EpisodeJob], workers: int) -> Iterator[EpisodeResult]:
    """Ray tasks on the cluster ``ray.init()`` connects to (a local one if none is running; RAY_ADDRESS selects one)."""
    try:
        import ray
    except ImportError:
        raise ImportError(
            "backend='ray' needs Ray: pip install 'vt-gym[ray]' (or pip install 'ray[default]'); or use backend='local'"
        ) from None
    if not ray.is_initialized():
        init_kwargs: dict = {"include_dashboard": False}
        if workers and not os.environ.get("RAY_ADDRESS"):  # num_cpus only when Ray starts a local instance
            init_kwargs["num_cpus"] = workers
        ray.init(**init_kwargs)
    remote = ray.remote(num_cpus=1)(_ray_episode)
    pending = [remote.remote(job) for job in jobs]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        for ref in pending:
            ray.cancel(ref)
