"""The comparison page: one row per run, sortable, with sparklines, links and errors."""

from __future__ import annotations

import re
from pathlib import Path

from skysense.cli import main
from skysense.core.files import write_json_atomic
from skysense.formats.run import iterations_csv_text
from skysense.report.campaign_page import build_campaign_page


def _summary(tmp_path: Path) -> dict:
    run = tmp_path / "runs" / "a__paper__truth__s0"
    run.mkdir(parents=True)
    rows = [{"frame": i, "t": float(i), "dist_nearest_cloud_m": 9000.0 - 1000 * i,
             "occupied_cells": 4, "inside_cells": min(i, 4)} for i in range(6)]
    (run / "iterations.csv").write_text(iterations_csv_text(rows))
    (run / "report.html").write_text("<html></html>")
    ok = {"run": run.name, "status": "ok", "clip": "a", "config": "paper", "variant": "",
          "model": "truth", "seed": 0, "wall_s": 3.5,
          "metrics": {"inside_share_lt7km": 0.97, "outliers_gt1km_share": 0.01,
                      "iteration_ms_median": 55.0, "first_inside_m": 8000.0}}
    other = {**ok, "run": "b__default__truth__s0", "clip": "b", "config": "default",
             "metrics": {"inside_share_lt7km": 0.5, "outliers_gt1km_share": 0.2,
                         "iteration_ms_median": 20.0}}
    bad = {"run": "c__paper__truth__s0", "status": "failed", "clip": "c", "config": "paper",
           "model": "truth", "seed": 0, "error": "c/clip.yaml: fps must be > 0 <here>"}
    return {"campaign": "demo", "counts": {"runs": 3, "ok": 2, "failed": 1}, "wall_s": 12.0,
            "runs_dir": "runs", "runs": [ok, other, bad]}


def test_page_has_every_run_sortable_with_sparklines_and_errors(tmp_path: Path):
    page = build_campaign_page(tmp_path, _summary(tmp_path)).read_text()
    body = page.split("<tbody>")[1].split("</tbody>")[0]
    assert body.count("<tr") == 3
    assert "href='runs/a__paper__truth__s0/report.html'" in page  # its own report exists
    assert "href='runs/b__default__truth__s0" not in page          # this one has none
    assert page.count("<polyline") == 1 and "no occupied cells" in page
    assert "fps must be &gt; 0 &lt;here&gt;" in page and "<here>" not in page
    assert "addEventListener('click'" in page and 'id="runs"' in page
    assert re.search(r"<td data-v='0.97' class='best'[^>]*>97.0</td>", page)  # best share
    assert re.search(r"<td data-v='20' class='best'>20</td>", page)          # fastest
    assert "http" not in page.replace("http-equiv", "")  # self-contained: nothing fetched


def test_skysense_report_on_a_campaign_folder_rebuilds_the_page(tmp_path: Path, capsys):
    write_json_atomic(tmp_path / "summary.json", _summary(tmp_path))
    assert main(["report", str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "report.html")
    assert "Campaign: demo" in (tmp_path / "report.html").read_text()
