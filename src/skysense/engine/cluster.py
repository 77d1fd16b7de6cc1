"""A Dask client: a local cluster of one single-threaded worker process per core, or a scheduler.

Campaigns and ``skysense sim --scheduler`` need the same two things: somewhere to run
independent jobs, and the certainty that every worker sees the files the jobs read and write.
On a laptop that is a ``LocalCluster`` listening on loopback only; on a cluster it is the
address of a running ``dask scheduler`` whose workers mount the data at the same paths.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import socket
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from skysense.core.errors import ConfigError, DataError
from skysense.core.optional import require

#: how long to wait for the first worker of an existing cluster (seconds)
WORKER_WAIT_S = 60.0


def local_cores() -> int:
    """The cores this process may use (a local cluster starts one worker on each)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` for the duration of the block.

    Args:
        scheduler: ``tcp://HOST:PORT`` of a running scheduler; None starts a local cluster.
        workers: the local cluster's worker processes (None: one per core); ignored with a
            scheduler, whose workers are whatever joined it.

    Raises:
        ConfigError: the scheduler cannot be reached, or no worker joins it in time.
        ImportError: Dask is not installed (with the pip command that installs it).
    """
    require("distributed", "campaigns and --scheduler")
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            try:
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise ConfigError(
                    f"--scheduler {scheduler}: no worker joined within {WORKER_WAIT_S:.0f} s "
                    "(start some with: dask worker " + scheduler + " --nthreads 1)"
                ) from None
            yield client
        return
    n = local_cores() if workers is None else int(workers)
    if n < 1:
        raise ConfigError(f"--workers must be at least 1, got {n}")
    import dask

    # Two of distributed's defaults slow a run down in a worker, so local clusters turn them
    # off (a shared cluster's operator decides for theirs):
    # - the workers' statistical profiler takes the GIL every 10 ms to walk the task's stack,
    #   and the pipeline is many short numpy calls from Python (worker.profile.enabled);
    # - the nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536 (to hand freed memory
    #   back to the OS). Setting it at all switches off glibc's sliding mmap threshold, so
    #   every array over 128 KiB (an 800x600 float image is 3.8 MB) is mmapped, page-faulted
    #   and unmapped anew: a flight-like 250 kt run's median iteration 98 -> 145 ms, its
    #   system time 4 -> 15 s, alone on the machine (issue 24: the "1.3x slower in a worker").
    #   None removes it from the spawn environment (distributed.nanny._get_env_variables);
    # - the event loop's watchdogs wake the worker's main thread 50 times a second (tick,
    #   20 ms), the dashboard's system monitor every 500 ms and the memory monitor every
    #   100 ms, and each wake-up takes the GIL from the run: at 1 s, 5 s and 1 s the same run's
    #   median went 126 -> 112 ms (alone: 98 ms).
    local_settings = {
        "distributed.worker.profile.enabled": False,
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
        "distributed.admin.tick.interval": "1s",
        "distributed.admin.system-monitor.interval": "5s",
        "distributed.worker.memory.monitor-interval": "1s",
    }
    with warnings.catch_warnings(), dask.config.set(local_settings):
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",  # loopback only: a laptop's cluster is nobody else's business
            dashboard_address="127.0.0.1:8787",
            silence_logs=logging.ERROR,
        )
    with cluster, Client(cluster) as client:
        yield client


def dashboard(client: Any, local: bool) -> str | None:
    """The dashboard's address, with a hint when it cannot draw (bokeh missing), or None."""
    services = client.scheduler_info().get("services", {})
    if "dashboard" not in services:
        return None
    link = str(client.dashboard_link)
    if local and importlib.util.find_spec("bokeh") is None:
        link += " (install bokeh>=3.1 to see it)"
    return link


def _probe(paths: Sequence[str]) -> dict:
    """Worker side: this worker's host, skysense version and which paths it cannot see."""
    import skysense

    return {
        "host": socket.gethostname(),
        "version": skysense.__version__,
        "missing": [p for p in paths if not os.path.exists(p)],
    }


def check_workers(client: Any, paths: Sequence[str | Path]) -> int:
    """Check that every worker runs this skysense and sees ``paths``; returns the worker count.

    Raises:
        DataError: a worker misses a path (the data must be on storage every worker mounts at
            the same path) or runs another skysense version.
    """
    import skysense

    wanted = [str(Path(p).resolve()) for p in paths]
    answers = client.run(_probe, wanted)
    for addr, info in sorted(answers.items()):
        if info["missing"]:
            raise DataError(
                f"worker {addr} on {info['host']} cannot see this path; clips, models and the "
                "output folder must be on storage every worker mounts at the same path",
                info["missing"][0],
            )
        if info["version"] != skysense.__version__:
            raise DataError(
                f"worker {addr} on {info['host']} runs skysense {info['version']}, this is "
                f"{skysense.__version__}: install the same version on every worker"
            )
    return len(answers)
