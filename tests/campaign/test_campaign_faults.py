"""A worker killed mid-run costs that run a retry, never a half-written run folder.

A watcher thread waits until some run is being built (its staging folder, named after the
worker's pid, exists beside the runs), then SIGKILLs that worker process. The campaign must
still finish every run, each folder whole, with no staging litter, and the killed run's
metrics must be those of a plain ``skysense run``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import threading
import time
from pathlib import Path

import pytest

from skysense.campaign import load_campaign, run_campaign
from skysense.campaign.task import RUN_INFO_FILE
from skysense.cli import main

distributed = pytest.importorskip("distributed")

RUN_FILES = ("config.yaml", "iterations.csv", "metrics.json", "grid.npz", "samples.npz",
             RUN_INFO_FILE)
STAGING = re.compile(r"^\.(?P<run>.+)\.staging-(?P<pid>\d+)-[0-9a-f]+$")


def _kill_first_busy_worker(runs: Path, workers: set[int], killed: dict, stop: threading.Event):
    while not stop.is_set():
        for p in runs.iterdir() if runs.is_dir() else ():
            m = STAGING.match(p.name)
            if m and int(m["pid"]) in workers and p.exists():
                os.kill(int(m["pid"]), signal.SIGKILL)
                killed.update(run=m["run"], pid=int(m["pid"]))
                return
        time.sleep(0.005)


def test_killed_worker_costs_a_retry_not_a_half_run(cluster_address: str, four_clips: Path,
                                                    tmp_path: Path):
    with distributed.Client(cluster_address) as client:
        pids = set(client.run(os.getpid).values())
    assert len(pids) == 2
    camp = load_campaign(None, {"clips": (str(four_clips / "flight*"),), "models": ("truth",),
                                "configs": ("paper", "default"), "report": False})
    out = tmp_path / "camp"
    killed: dict = {}
    stop = threading.Event()
    watcher = threading.Thread(target=_kill_first_busy_worker,
                               args=(out / "runs", pids, killed, stop), daemon=True)
    watcher.start()
    try:
        result = run_campaign(camp, out, scheduler=cluster_address, echo=lambda s: None)
    finally:
        stop.set()
        watcher.join(5)
    assert killed, "no run was seen in progress"
    assert result.counts["ok"] == 8 and result.counts["failed"] == 0
    runs = out / "runs"
    assert sorted(p.name for p in runs.iterdir()) == sorted(s.name for s in camp.runs)
    for spec in camp.runs:
        for name in RUN_FILES:
            assert (runs / spec.name / name).is_file(), (spec.name, name)
    info = json.loads((runs / killed["run"] / RUN_INFO_FILE).read_text())
    assert not info["worker"].endswith(f":{killed['pid']}")  # finished by another process
    ref = tmp_path / "ref"
    spec = next(s for s in camp.runs if s.name == killed["run"])
    assert main(["run", "--clip", spec.clip, "--mask-source", "truth", "--config", spec.config,
                 "--out", str(ref), "--no-report"]) == 0
    timing = {"iteration_ms_median", "iteration_ms_p95", "realtime_factor", "peak_rss_mb"}
    mine = json.loads((runs / spec.name / "metrics.json").read_text())
    theirs = json.loads((ref / "metrics.json").read_text())
    assert {k: v for k, v in mine.items() if k not in timing} == {
        k: v for k, v in theirs.items() if k not in timing}
