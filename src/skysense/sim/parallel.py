"""Rendering on all cores, and writing outputs aside before moving them into place."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

#: a progress wrapper: (iterable, total, description) -> iterable
Progress = Callable[[Iterable[Any], int, str], Iterable[Any]]


def limit_blas_threads() -> object:
    """Limit BLAS to one thread in this process; returns the limiter.

    The renderer's matrix products are tiny ((N, 3) x (3, K)); a multi-threaded OpenBLAS
    spends most of their time spinning, up to 8x slower on a busy machine.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _bootstrap(initializer: Callable[..., None] | None, initargs: tuple) -> None:
    """Worker start-up: one BLAS thread per process (the processes are the parallelism)."""
    _LIMITS.append(limit_blas_threads())
    if initializer is not None:
        initializer(*initargs)


_LIMITS: list = []
#: while ``use_mapper`` is active, ``parallel_map`` hands its work to this map instead of local
#: processes (``skysense sim --scheduler``: skysense.engine's Dask map)
_MAPPERS: list[Callable[..., Iterable[Any]]] = []


@contextmanager
def use_mapper(mapper: Callable[..., Iterable[Any]]) -> Iterator[None]:
    """Within the block, ``parallel_map`` calls ``mapper(fn, items, initializer, initargs)``,
    which must return the results in item order."""
    _MAPPERS.append(mapper)
    try:
        yield
    finally:
        _MAPPERS.remove(mapper)


def default_workers() -> int:
    """All the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: seconds a spawned worker takes to start (a fresh interpreter importing NumPy, OpenCV and
#: the renderer; measured 1 to 1.5 s on this project's 2-core machine): work shorter than this
#: per worker runs faster in fewer processes
SPAWN_S = 1.5


def workers_for(work_s: float | None, workers: int, n_items: int) -> int:
    """How many processes to use: at most ``workers`` and ``n_items``, and no more than the
    estimated single-process seconds ``work_s`` pay for at ``SPAWN_S`` each (None: no cap)."""
    n = min(workers, max(1, n_items))
    if work_s is not None:
        n = min(n, max(1, int(work_s / SPAWN_S)))
    return n


def parallel_map(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    workers: int | None,
    initializer: Callable[..., None] | None = None,
    initargs: tuple = (),
    progress: Progress | None = None,
    desc: str = "",
    work_s: float | None = None,
) -> Iterator[Any]:
    """``map(fn, items)`` in order, in ``workers`` processes (1: in this process).

    Workers are started with "spawn" so they never inherit a progress bar's thread or other
    state; results come back in the order of ``items``, so outputs never depend on timing.
    ``work_s``, the caller's estimate of the whole job's seconds in one process, keeps small
    jobs from paying more in worker start-up than they save (``workers_for``).
    """
    if _MAPPERS:  # another engine (use_mapper); ``workers`` is then the engine's business
        it = _MAPPERS[-1](fn, items, initializer, initargs)
        yield from (progress(it, len(items), desc) if progress else it)
        return
    n = workers_for(work_s, default_workers() if workers is None else max(1, int(workers)),
                    len(items))
    if n == 1:
        limiter = limit_blas_threads()
        try:
            if initializer is not None:
                initializer(*initargs)
            it: Iterable[Any] = map(fn, items)
            yield from (progress(it, len(items), desc) if progress else it)
        finally:
            limiter.restore_original_limits()
        return
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        n, mp_context=ctx, initializer=_bootstrap, initargs=(initializer, initargs)
    ) as pool:
        it = pool.map(fn, items, chunksize=1)
        yield from (progress(it, len(items), desc) if progress else it)
