"""Run a campaign: skip what is finished, send the rest to Dask, summarise, build the page.

The submitting process plans (every config is loaded and every input hashed here), writes
the summary as runs come back, and removes what killed workers left behind. The workers
only run ``task.execute_run``; they need the same skysense and the same paths.
"""

from __future__ import annotations

import shutil
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from skysense.campaign.expand import Campaign, RunSpec
from skysense.campaign.inputs import clip_hash, input_hash
from skysense.campaign.summary import (
    RUNS_DIR,
    counts,
    finished_row,
    pending_row,
    write_summary,
)
from skysense.campaign.task import RunTask, execute_run, one_line
from skysense.core.files import check_replaceable, recover_folder, write_text_atomic, writing
from skysense.core.progress import progress_bar, progress_enabled

CAMPAIGN_FILE = "campaign.yaml"  #: the resolved campaign, written into its folder (the marker)
SUMMARY_EVERY_S = 2.0


@dataclass
class CampaignResult:
    """What a campaign did: its rows in campaign order, their counts, its wall time."""

    folder: Path
    rows: list[dict]
    counts: dict[str, int]
    wall_s: float
    page: Path | None = None


def resolved_yaml(campaign: Campaign) -> str:
    """The campaign as a file that runs exactly these runs again (absolute paths)."""
    groups = [
        {
            "clips": [s.clip],
            "configs": [{"config": s.config, "label": s.config_label,
                         "overrides": dict(s.overrides)}],
            "overrides": [{"label": s.variant}] if s.variant else [{}],
            "models": [s.model],
            "seeds": [s.seed],
        }
        for s in campaign.runs
    ]
    o = campaign.options
    data = {"name": campaign.name, "max_frames": o.max_frames, "conf": o.conf,
            "threads": o.threads, "report": o.report, "groups": groups}
    head = f"# written by skysense campaign from {campaign.source or 'the command line'}\n"
    return head + yaml.safe_dump(data, sort_keys=False)


def plan(campaign: Campaign, folder: Path, force: bool) -> tuple[dict[str, dict], list[RunTask]]:
    """Each run's row so far (reused or pending) and the tasks still to run."""
    rows: dict[str, dict] = {}
    todo: list[RunTask] = []
    digests: dict[str, str] = {}
    for spec in campaign.runs:
        if spec.clip not in digests:
            digests[spec.clip] = clip_hash(spec.clip) if Path(spec.clip).is_dir() else "missing"
        h = input_hash(spec, campaign.configs[spec.name], campaign.options, digests[spec.clip])
        out = folder / RUNS_DIR / spec.name
        row = None if force else finished_row(out, h, campaign.options.report)
        if row is None:
            row = pending_row(spec.params(), h)
            todo.append(RunTask(spec, campaign.configs[spec.name], campaign.options, str(out), h))
        rows[spec.name] = row
    return rows, todo


def _shared_paths(folder: Path, specs: list[RunSpec]) -> list[Path]:
    paths = {folder.resolve()}
    for s in specs:
        paths.add(Path(s.clip).parent)
        if Path(s.model).is_absolute():
            paths.add(Path(s.model))
    return sorted(paths)


def _execute(client: object, todo: list[RunTask], rows: dict[str, dict], on_row: Callable,
             echo: Callable[[str], None]) -> None:
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    futures = {
        client.submit(execute_run, t, key=f"skysense-run-{t.spec.name}-{token}"): t  # type: ignore
        for t in todo
    }
    bar = progress_bar(len(todo), "campaign", "run")
    done = failed = 0
    try:
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # the worker died on every try (KilledWorker), or worse
                row = {**rows[task.spec.name], "status": "failed",
                       "error": f"a worker was lost running it: {one_line(exc)}"}
            rows[task.spec.name] = row
            done += 1
            failed += row["status"] != "ok"
            bar.update(1)
            bar.set_postfix(failed=failed, refresh=False)
            if not progress_enabled():
                note = f" ({row['error']})" if row["status"] != "ok" else ""
                echo(f"[{done}/{len(todo)}] {task.spec.name}: {row['status']}{note}")
            on_row()
    finally:
        bar.close()
        client.cancel(list(futures))  # type: ignore[attr-defined]


def run_campaign(
    campaign: Campaign,
    folder: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    force: bool = False,
    echo: Callable[[str], None] = print,
) -> CampaignResult:
    """Run every run of ``campaign`` not finished with the same inputs into ``folder``.

    Args:
        campaign: from ``load_campaign``.
        folder: the campaign folder (new, empty, or an earlier campaign's).
        scheduler: a Dask scheduler's address; None starts a local cluster.
        workers: the local cluster's worker processes (None: one per core).
        force: run every run again, finished or not.
        echo: where the dashboard address and notes go.

    Raises:
        DataError: ``folder`` is another kind of folder, or a worker cannot see the data.
    """
    from skysense.engine.cluster import check_workers, dashboard, dask_client

    t0 = time.perf_counter()
    folder = Path(folder)
    check_replaceable(folder, CAMPAIGN_FILE, "campaign")
    new = not folder.exists()
    try:
        with writing(folder, folder):
            (folder / RUNS_DIR).mkdir(parents=True, exist_ok=True)
        write_text_atomic(folder / CAMPAIGN_FILE, resolved_yaml(campaign))
        rows, todo = plan(campaign, folder, force)
        write_summary(folder, campaign.name, [rows[s.name] for s in campaign.runs])
    except BaseException:
        if new:  # a refused write before any run: leave nothing behind
            shutil.rmtree(folder, ignore_errors=True)
        raise
    last = [0.0]

    def ordered() -> list[dict]:
        return [rows[s.name] for s in campaign.runs]

    def on_row() -> None:
        if time.perf_counter() - last[0] > SUMMARY_EVERY_S:
            write_summary(folder, campaign.name, ordered())
            last[0] = time.perf_counter()

    reused = len(campaign.runs) - len(todo)
    echo(f"campaign '{campaign.name}': {len(campaign.runs)} runs, {reused} finished earlier with "
         f"the same inputs, {len(todo)} to run")
    try:
        if todo:
            with dask_client(scheduler, workers) as client:
                link = dashboard(client, local=scheduler is None)
                if link:
                    echo(f"dashboard: {link}")
                check_workers(client, _shared_paths(folder, [t.spec for t in todo]))
                _execute(client, todo, rows, on_row, echo)
    finally:
        for spec in campaign.runs:  # what killed workers left half-written beside the runs
            recover_folder(folder / RUNS_DIR / spec.name)
        wall = time.perf_counter() - t0
        data = write_summary(folder, campaign.name, ordered(), wall_s=round(wall, 3))
    from skysense.report.campaign_page import build_campaign_page

    page = build_campaign_page(folder, data)
    return CampaignResult(folder, ordered(), counts(ordered()), wall, page)
