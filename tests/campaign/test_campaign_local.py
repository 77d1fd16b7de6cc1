"""A campaign on a 2-worker local cluster gives what `skysense run` gives, run by run.

4 clips x 2 configs (paper, default at a 50 m baseline) with the clips' masks; the campaign
starts its own LocalCluster (loopback only), and two of its 8 run folders (one per config) are
compared with a plain ``skysense run`` of the same clip and config: every metric that is not a
timing or a memory figure, every iterations.csv column likewise, and the grids, must be
identical.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from skysense.campaign import load_campaign, read_summary, run_campaign
from skysense.cli import main
from skysense.formats.run import read_grid_npz, read_iterations_csv

#: what depends on the machine's load, not on the inputs
TIMING = {"iteration_ms_median", "iteration_ms_p95", "realtime_factor", "peak_rss_mb"}
#: (wind_ms and adjust_ms: the milliseconds the wind estimate and the adjustment took)
TIMING_COLUMNS = {"iteration_ms", "segment_ms", "rss_mb", "wind_ms", "adjust_ms"}

CAMPAIGN = """
name: four-by-two
clips: [{clips}/flight*]
configs: [paper, default]
overrides: [{{label: b50, sampling.baseline_m: 50}}]
models: [truth]
report: false
"""


@pytest.fixture(scope="module")
def campaign_run(four_clips: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The campaign file and its folder, after one run of the command."""
    tmp = tmp_path_factory.mktemp("campaign")
    spec = tmp / "four-by-two.yaml"
    spec.write_text(CAMPAIGN.format(clips=four_clips))
    out = tmp / "out"
    assert main(["campaign", str(spec), "--out", str(out), "--workers", "2"]) == 0
    return spec, out


def _same_rows(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b) > 0
    for ra, rb in zip(a, b, strict=True):
        for k in ra.keys() - TIMING_COLUMNS:
            va, vb = ra[k], rb[k]
            assert (math.isnan(va) and math.isnan(vb)) or va == vb, k


def test_campaign_metrics_equal_skysense_run(campaign_run, four_clips: Path, tmp_path: Path):
    _spec, out = campaign_run
    summary = read_summary(out)
    assert summary["counts"] == {"runs": 8, "ok": 8, "failed": 0, "pending": 0, "reused": 0}
    names = sorted(r["run"] for r in summary["runs"])
    assert names == sorted(f"flight{k}__{c}__b50__truth__s0" for k in range(4)
                           for c in ("paper", "default"))
    # re-run two of the eight alone (one per config, on different clips and workers); every
    # run's summary row must hold its metrics.json
    alone = {("flight0", "paper"), ("flight3", "default")}
    for row in summary["runs"]:
        clip, config = row["clip"], row["config"]
        run_dir = out / "runs" / row["run"]
        mine = json.loads((run_dir / "metrics.json").read_text())
        assert row["metrics"] == mine  # the summary holds the run's metrics.json
        assert mine["sample_frames"] > 5 and mine["inside_share_lt7km"] is not None
        if (clip, config) not in alone:
            continue
        ref = tmp_path / row["run"]
        assert main(["run", "--clip", str(four_clips / clip), "--mask-source", "truth",
                     "--config", config, "--baseline-m", "50", "--out", str(ref),
                     "--no-report", "--threads", "1"]) == 0  # the campaign's threads: 1
        theirs = json.loads((ref / "metrics.json").read_text())
        assert mine.keys() == theirs.keys()
        assert {k: v for k, v in mine.items() if k not in TIMING} == {
            k: v for k, v in theirs.items() if k not in TIMING}
        _same_rows(read_iterations_csv(run_dir / "iterations.csv"),
                   read_iterations_csv(ref / "iterations.csv"))
        g1, g2 = read_grid_npz(run_dir / "grid.npz"), read_grid_npz(ref / "grid.npz")
        assert g1.keys() == g2.keys()
        for k in g1:
            np.testing.assert_array_equal(g1[k], g2[k], err_msg=k)


def test_summary_csv_has_a_row_per_run_with_its_parameters(campaign_run):
    _spec, out = campaign_run
    lines = (out / "summary.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["run", "status", "error"] and "inside_share_lt7km" in header
    assert len(lines) == 9
    first = dict(zip(header, lines[1].split(","), strict=False))
    assert first["status"] == "ok" and first["model"] == "truth" and first["variant"] == "b50"
    assert (out / "report.html").is_file() and (out / "campaign.yaml").is_file()


def test_rerun_skips_finished_runs_and_reruns_changed_inputs(campaign_run, four_clips: Path):
    spec, out = campaign_run
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    again = run_campaign(load_campaign(spec), out, workers=1, echo=lambda s: None)
    assert again.counts["reused"] == 8 and again.counts["ok"] == 8
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()} == before
    # flight2 changes (one frame touched): its two runs run again, the six others do not
    frame = four_clips / "flight2" / "frames" / "000003.png"
    st = frame.stat()
    os.utime(frame, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    try:
        third = run_campaign(load_campaign(spec), out, workers=1, echo=lambda s: None)
    finally:
        os.utime(frame, ns=(st.st_atime_ns, st.st_mtime_ns))
    rerun = sorted(r["run"] for r in third.rows if not r.get("reused"))
    assert rerun == ["flight2__default__b50__truth__s0", "flight2__paper__b50__truth__s0"]
    assert third.counts["ok"] == 8


def test_a_bad_clip_is_recorded_and_the_campaign_goes_on(four_clips: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture):
    """With the shipped model (one onnxruntime thread per worker, as --threads 1)."""
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "clip.yaml").write_text("format: skysense-clip/1\nfps: [oops\n")
    out = tmp_path / "out"
    rc = main(["campaign", str(four_clips / "flight0"), str(bad), "--model", "shipped",
               "--config", "default", "--max-frames", "6", "--no-report", "--workers", "1",
               "--out", str(out)])
    assert rc == 1
    rows = {r["clip"]: r for r in read_summary(out)["runs"]}
    assert rows["flight0"]["status"] == "ok"
    assert rows["broken"]["status"] == "failed"
    err = rows["broken"]["error"]
    assert "clip.yaml" in err and "\n" not in err and "Traceback" not in err
    assert not (out / "runs" / "broken__default__shipped__s0").exists()
    assert "failed: broken__default__shipped__s0" in capsys.readouterr().err
    ref = tmp_path / "ref"
    assert main(["run", "--clip", str(four_clips / "flight0"), "--threads", "1",
                 "--max-frames", "6", "--no-report", "--out", str(ref)]) == 0
    theirs = json.loads((ref / "metrics.json").read_text())
    mine = rows["flight0"]["metrics"]
    assert {k: v for k, v in mine.items() if k not in TIMING} == {
        k: v for k, v in theirs.items() if k not in TIMING}
