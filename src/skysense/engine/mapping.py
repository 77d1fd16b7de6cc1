"""``sim``'s ordered parallel map, on a Dask cluster instead of local processes.

The renderers hand ``parallel_map`` a worker initializer (build the world once per process)
and a function of one item. Here the initializer runs once per worker process per job, the
items go out in chunks (a 100,000-image dataset is thousands of tasks, not 100,000), and the
results come back in item order, so the files written are the ones a local render writes.
"""

from __future__ import annotations

import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: worker side: the job whose initializer ran last in this process, and a lock that keeps two
#: jobs (or two threads of a multi-threaded worker) from sharing the renderer's module state
_CURRENT: dict[str, str] = {}
_LOCK = threading.Lock()
_BLAS: list = []


def _run_chunk(fn: Callable, setup: tuple, chunk: Sequence[Any]) -> list[Any]:
    initializer, initargs, token = setup
    with _LOCK:
        if not _BLAS:
            from threadpoolctl import threadpool_limits

            _BLAS.append(threadpool_limits(limits=1, user_api="blas"))
        if _CURRENT.get("token") != token:
            if initializer is not None:
                initializer(*initargs)
            _CURRENT["token"] = token
        return [fn(item) for item in chunk]


def chunk_size(n_items: int, n_workers: int) -> int:
    """Items per task: about 8 tasks per worker (for balance), at most 64 items (for progress)."""
    return max(1, min(64, n_items // max(1, 8 * n_workers)))


def dask_mapper(client: Any) -> Callable[..., Iterator[Any]]:
    """A ``(fn, items, initializer, initargs) -> results in order`` map on ``client``'s workers.

    A worker killed mid-chunk costs that chunk a retry on another worker (Dask reschedules it);
    the renderers write each file whole from its item alone, so a retry rewrites the same bytes.
    """

    def mapper(
        fn: Callable, items: Sequence[Any], initializer: Callable | None, initargs: tuple
    ) -> Iterator[Any]:
        items = list(items)
        token = uuid.uuid4().hex
        [setup] = client.scatter([(initializer, initargs, token)], hash=False)
        step = chunk_size(len(items), len(client.scheduler_info().get("workers", {})) or 1)
        name = getattr(fn, "__name__", "map")
        futures = [
            client.submit(_run_chunk, fn, setup, items[i : i + step], key=f"{name}-{token}-{i}")
            for i in range(0, len(items), step)
        ]
        try:
            for fut in futures:
                yield from fut.result()
                fut.release()
        finally:
            client.cancel(futures)

    return mapper


@contextmanager
def render_on(scheduler: str | None, out: str | Path) -> Iterator[None]:
    """Within the block, ``sim`` renders on the Dask cluster at ``scheduler`` (None: locally).

    Checks first that every worker sees the folder ``out`` is written next to.
    """
    if not scheduler:
        yield
        return
    from skysense.engine.cluster import check_workers, dask_client
    from skysense.sim.parallel import use_mapper

    parent = Path(out).resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    with dask_client(scheduler) as client:
        check_workers(client, [parent])
        with use_mapper(dask_mapper(client)):
            yield
