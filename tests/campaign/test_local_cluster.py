"""The local cluster's workers run a pipeline as fast as a process started alone: none of
distributed's defaults that slowed it (issue 24) reach them."""

from __future__ import annotations

import os

import pytest

pytest.importorskip("distributed")

from skysense.engine.cluster import dask_client


def _worker_settings() -> dict:
    import dask

    return {
        "malloc_trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
        "tick": dask.config.get("distributed.admin.tick.interval"),
        "profile": dask.config.get("distributed.worker.profile.enabled"),
    }


def test_local_workers_keep_glibc_malloc_and_quiet_watchdogs(monkeypatch) -> None:
    """MALLOC_TRIM_THRESHOLD_ (the nanny's 65536) switches off glibc's sliding mmap threshold:
    every array over 128 KiB is then mapped and unmapped anew (98 -> 145 ms a frame)."""
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with dask_client(workers=1) as client:
        got = list(client.run(_worker_settings).values())
    assert got == [{"malloc_trim": None, "tick": "1s", "profile": False}]
