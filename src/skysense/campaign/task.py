"""One campaign run on a worker: the same ``run_clip`` as ``skysense run``, staged and swapped in.

The run folder is built aside by ``run_clip`` (``core.files.staged_folder``) and swapped in
whole, with its report and ``campaign-run.json`` already inside, so a worker killed at any
instant leaves either the earlier folder or none, never a half-written one; Dask then runs the
task again elsewhere. Bad input (a broken clip, a model that rejects the frames) is not an
exception for the campaign: it comes back as a failed row with its one-line error.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from skysense.campaign.expand import RunSpec
from skysense.campaign.spec import RunOptions
from skysense.core.errors import SkysenseError
from skysense.core.files import write_json_atomic
from skysense.formats.run import METRICS_FILE, read_metrics_json
from skysense.inference.config import PipelineConfig

#: written into each campaign run folder, last, before the swap: the run's parameters and
#: input hash (what a re-run compares) and where and how long it ran
RUN_INFO_FILE = "campaign-run.json"


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable; paths absolute)."""

    spec: RunSpec
    config: PipelineConfig
    options: RunOptions
    out: str  #: the run folder
    input_hash: str




def setup_process(threads: int) -> None:
    """Once per worker process: OpenCV and BLAS use ``threads`` threads (the processes are
    the parallelism; a 64-core node with 64 workers must not start 64 x 64 threads)."""
    from skysense.inference.threads import limit_threads

    limit_threads(threads)


def worker_segmenter(model: str, conf: float | None, threads: int) -> Any:
    """This process's segmenter for ``model``: one onnxruntime session per worker process,
    opened on its first run and reused by the runs after it (until the file changes)."""
    try:
        st = os.stat(model)
        stamp: tuple = (st.st_size, st.st_mtime_ns)
    except OSError:  # truth, shipped, classical
        stamp = ()
    return _open_segmenter(model, conf, threads, stamp)


@lru_cache(maxsize=8)
def _open_segmenter(model: str, conf: float | None, threads: int, stamp: tuple) -> Any:
    from skysense.inference.sources import open_segmenter

    return open_segmenter(model, conf, threads)


def one_line(exc: BaseException) -> str:
    """An error as one line: a SkysenseError's own text, else ``Type: message``."""
    text = str(exc) if isinstance(exc, SkysenseError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split()) or type(exc).__name__


def execute_run(task: RunTask) -> dict:
    """Run ``task`` into its folder; the summary row (parameters, status, error, metrics)."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {**task.spec.params(), "input_hash": task.input_hash}
    try:
        metrics = _run(task, row)
    except SkysenseError as exc:
        row.update(status="failed", error=one_line(exc))
    except Exception as exc:  # a bug: keep the campaign going, keep the traceback
        row.update(status="failed", error=one_line(exc), traceback=traceback.format_exc())
    else:
        row.update(status="ok", error="", metrics=metrics)
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _run(task: RunTask, row: dict) -> dict:
    import numpy as np

    from skysense.formats import read_clip
    from skysense.inference.recording import reset_peak_rss
    from skysense.inference.runner import run_clip

    opts, spec = task.options, task.spec
    setup_process(opts.threads)
    truth = spec.model == "truth"
    seg = None if truth else worker_segmenter(spec.model, opts.conf, opts.threads)
    clip = read_clip(spec.clip)
    reset_peak_rss()  # this run's peak, not the worker's since it started
    t0 = time.perf_counter()

    def finish(staged: Path) -> None:
        if opts.report:
            from skysense.report import build_report

            build_report(staged)
        info = {**row, "status": "ok", "wall_s": round(time.perf_counter() - t0, 3),
                "worker": f"{socket.gethostname()}:{os.getpid()}",
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        write_json_atomic(staged / RUN_INFO_FILE, info)

    run_clip(
        clip,
        task.out,
        task.config,
        segmenter=seg,
        mask_source="truth" if truth else "model",
        show_progress=False,
        rng=np.random.default_rng(spec.seed),
        max_frames=opts.max_frames,
        finish=finish,
    )
    return read_metrics_json(Path(task.out) / METRICS_FILE)  # as written: NaN is null
