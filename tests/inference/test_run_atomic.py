"""A run folder is replaced whole: SIGKILL at any moment leaves the old run or the new one.

Before, ``skysense run`` into an earlier run replaced files one by one, so a kill mid-way left
new iterations.csv, metrics.json and grids beside the old plots/ and report.html. Each kill
below lands at a random moment of a new run into the folder (seeded, spread over start-up,
the frames, the report and the swap); afterwards the folder must be byte for byte the run it
held before, or a complete new run whose every file is newer than the start of that run.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from skysense.cli import main


def _snapshot(run: Path) -> dict[str, str]:
    return {str(p.relative_to(run)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(run.rglob("*")) if p.is_file()}


def _cmd(clip: Path, out: Path, baseline: int) -> list[str]:
    # the paper's config: the cheapest pipeline; what is checked is the swap, not the estimate
    return [sys.executable, "-m", "skysense", "run", "--clip", str(clip), "--mask-source",
            "truth", "--config", "paper", "--baseline-m", str(baseline), "--out", str(out)]


def _env() -> dict[str, str]:
    return dict(os.environ, SKYSENSE_PROGRESS="0")


def _is_complete_run(run: Path, baseline: int, names: set[str], since_ns: int) -> bool:
    files = [p for p in run.rglob("*") if p.is_file()]
    return ({str(p.relative_to(run)) for p in files} == names
            and f"baseline_m: {float(baseline)}" in (run / "config.yaml").read_text()
            and all(p.stat().st_mtime_ns >= since_ns for p in files))


def test_sigkill_at_random_moments_leaves_the_old_run_or_the_new_one(tmp_path, tiny_clip):
    clip = tiny_clip(tmp_path / "clip", n=20, size=(128, 96))
    run, ref = tmp_path / "run", tmp_path / "ref"
    t0 = time.perf_counter()
    subprocess.run(_cmd(clip, run, 10), env=_env(), check=True, capture_output=True)
    duration = time.perf_counter() - t0
    subprocess.run(_cmd(clip, ref, 20), env=_env(), check=True, capture_output=True)
    names = {10: set(_snapshot(run)), 20: set(_snapshot(ref))}
    assert "report.html" in names[10] and any(n.startswith("plots/") for n in names[10])
    current, held = 10, _snapshot(run)
    rng = np.random.default_rng(13)
    moments = sorted(rng.uniform(lo, hi) for lo, hi in
                     ((0.05, 0.3), (0.3, 0.6), (0.6, 0.85), (0.85, 1.1)))
    outcomes = []
    for frac in moments:
        new = 20 if current == 10 else 10
        since = time.time_ns()
        proc = subprocess.Popen(_cmd(clip, run, new), env=_env(), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(frac * duration)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        now = _snapshot(run)
        if now == held:
            outcomes.append("old")
        else:
            assert _is_complete_run(run, new, names[new], since), (frac, sorted(now))
            outcomes.append("new")
            current, held = new, now
    assert len(outcomes) >= 3
    print("kill outcomes:", list(zip(np.round(moments, 2).tolist(), outcomes, strict=True)))
    # a later run cleans up what the killed ones left beside the folder
    assert main(["run", "--clip", str(clip), "--mask-source", "truth", "--baseline-m", "10",
                 "--out", str(run), "--no-report"]) == 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run.")]


def test_run_into_a_folder_that_is_not_a_run_is_refused(tmp_path, tiny_clip, capsys) -> None:
    clip = tiny_clip(tmp_path / "clip")
    other = tmp_path / "photos"
    other.mkdir()
    (other / "holiday.jpg").write_bytes(b"keep me")
    assert main(["run", "--clip", str(clip), "--mask-source", "truth", "--out", str(other),
                 "--no-report"]) == 1
    assert "not a skysense run" in capsys.readouterr().err
    assert (other / "holiday.jpg").read_bytes() == b"keep me"
    assert sorted(p.name for p in other.iterdir()) == ["holiday.jpg"]
