"""The report: figures drawn from a run folder's files, the radar's colours, one-file HTML."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skysense.formats.clip import write_text_atomic
from skysense.formats.run import iterations_csv_text, write_metrics_json, write_npz_atomic
from skysense.inference.config import GridConfig
from skysense.inference.grid import OccupancyGrid, grid2d_states


def _radar_inputs(free_occluded: bool) -> dict:
    g = OccupancyGrid(GridConfig(), 2)
    cell = (np.array([20, 3]) + 0.5) * 300.0  # 6.24 km away, 9.7° right of the nose
    for _ in range(4):
        g.update(np.repeat(cell[None], 25, axis=0))
    prob, k0 = g.dense_window(np.zeros(2), 20000.0)
    st = grid2d_states(
        prob, k0, 300.0, np.zeros(2), 0.0, math.radians(60), 20000.0, 0.5, free_occluded
    )
    return {
        "p2d": prob,
        "state2d": st,
        "k0": k0,
        "aircraft_ne": np.zeros(2),
        "heading_rad": np.array(0.0),
    }


def _pixel(fig, theta: float, r_km: float) -> np.ndarray:
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    x, y = fig.axes[0].transData.transform((theta, r_km))
    return img[round(img.shape[0] - y), round(x)].astype(int)


def test_radar_colours_free_occluded_and_cloud() -> None:
    from skysense.report.plots import radar_figure

    d = _radar_inputs(True)
    fig = radar_figure(d["p2d"], d["state2d"], d["k0"], 300.0, d["aircraft_ne"], 0.0, 0.5)
    bearing = math.atan2(1050.0, 6150.0)
    cloud = _pixel(fig, bearing, 6.24)
    free = _pixel(fig, math.radians(-15), 3.0)
    shadow = _pixel(fig, bearing, 12.0)
    outside = _pixel(fig, math.radians(100), 11.0)
    assert cloud[2] > cloud[0] + 40  # blue
    assert free.min() > 240  # white
    for px in (shadow, outside):  # orange: red high, blue low
        assert px[0] > 200 and px[2] < 120
    # nose up and clockwise: the cell east of north appears right of the nose, not left
    assert _pixel(fig, -bearing, 6.24).min() > 240
    plain = _radar_inputs(False)
    fig2 = radar_figure(plain["p2d"], plain["state2d"], plain["k0"], 300.0, np.zeros(2), 0.0, 0.5)
    grey = _pixel(fig2, math.radians(-15), 3.0)
    assert abs(grey[0] - grey[2]) < 10 and 200 < grey[0] < 240  # no free/occluded states: grey


def _fake_run(root: Path, truth: bool, wind: bool = False) -> Path:
    rng = np.random.default_rng(0)
    rows = []
    for i in range(30):
        d = 15000.0 - 400.0 * i
        inside = int(max(0, 40 - d / 400)) if truth else 0
        row = {
            "frame": 10 * i,
            "t": float(i),
            "baseline_m": 200.0,
            "features_detected": 300,
            "features_tracked": 20 * i,
            "features": 300 + 20 * i,
            "segmented_px": 20000,
            "density": (300 + 20 * i) / 20000,
            "lost_untrackable": int(rng.integers(0, 20)),
            "lost_contour": 3,
            "lost_ransac": 2,
            "lost_reprojection": 1,
            "lost_implausible": 4,
            "lost_cluster": 0,
            "points_triangulated": 200,
            "occupied_cells": inside + 3,
            "iteration_ms": 100.0 + i,
            "segment_ms": 0.0,
            "dist_nearest_cloud_m": d if truth else math.nan,
        }
        if truth:
            row.update(
                {
                    "inside_cells": inside,
                    "outside_cells": 3,
                    "outlier_0_250": 1,
                    "outlier_251_500": 1,
                    "outlier_501_1000": 1,
                    "outlier_1001_2000": 0,
                    "outlier_2001_5000": 0,
                    "outlier_gt_5000": 0,
                }
            )
        if wind:  # the estimate settles from 0 onto the true 3 m/s easterly drift
            row.update({"wind_n_ms": 0.0, "wind_e_ms": 3.0 * min(i / 10, 1.0), "wind_d_ms": 0.0,
                        "wind_sigma_ms": 5.0 / (1 + i), "true_wind_n": 0.0, "true_wind_e": 3.0})
        rows.append(row)
    write_text_atomic(root / "iterations.csv", iterations_csv_text(rows))
    write_text_atomic(root / "config.yaml", "name: test\n")
    write_metrics_json(
        root / "metrics.json",
        {
            "frames": 300,
            "sample_frames": 30,
            "has_truth": truth,
            "critical_distance_m": 3670.9 if truth else None,
            "reliable_before_critical": True if truth else None,
            "margin_m": 4000.0 if truth else None,
            "speed_kt": 250.0,
        },
    )
    radar = _radar_inputs(True)
    arrays = {
        "cell_m": np.array(300.0),
        "occupied_threshold": np.array(0.5),
        "n_snapshots": np.array(2),
        "keys3d": np.array([[20, 0, -3]]),
        "p3d": np.array([0.9]),
    }
    for i, dist in enumerate((8000.0, 4000.0)):
        arrays.update({f"snap{i}_{k}": v for k, v in radar.items()})
        arrays.update(
            {
                f"snap{i}_label": np.array(f"{dist / 1000:.0f} km"),
                f"snap{i}_frame": np.array(i),
                f"snap{i}_t": np.array(float(i)),
                f"snap{i}_dist_m": np.array(dist),
                f"snap{i}_C": np.zeros(3),
                f"snap{i}_keys3d": np.array([[20, 0, -3], [21, 0, -3]]),
                f"snap{i}_p3d": np.array([0.9, 0.6]),
            }
        )
    if truth:
        arrays["truth_lo"] = np.array([[5500.0, -500.0, -1500.0]])
        arrays["truth_hi"] = np.array([[7000.0, 500.0, -500.0]])
    write_npz_atomic(root / "grid.npz", arrays)
    return root


@pytest.mark.parametrize("truth", [True, False], ids=["truth", "no-truth"])
def test_report_from_files_is_one_self_contained_page(tmp_path: Path, truth: bool) -> None:
    from skysense.report import build_report

    run = _fake_run(tmp_path, truth)
    page = build_report(run)
    assert page == run / "report.html"
    names = sorted(p.stem for p in (run / "plots").glob("*.png"))
    assert names == [
        "fig03a_radar",
        "fig08_features",
        "fig09_losses",
        "fig10_inside_outside",
        "fig11_snapshots3d",
        "fig12_outliers",
    ]
    text = page.read_text()
    assert text.count("data:image/png;base64,") == 6
    assert "<script" not in text and "http" not in text and "src='plots" not in text
    assert ("existed before the critical" in text) == truth


def test_report_of_a_folder_that_is_not_a_run_is_one_clear_error(tmp_path: Path) -> None:
    from skysense.cli import main

    assert main(["report", str(tmp_path)]) == 1


def test_runtime_and_report_import_without_torch() -> None:
    code = (
        "import sys, skysense.inference, skysense.inference.runner, skysense.report, "
        "skysense.report.plots; "
        "bad = [m for m in ('torch', 'torchvision', 'kornia', 'albumentations') "
        "if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_every_figure_has_a_sentence_saying_what_it_shows(tmp_path: Path) -> None:
    """Captions were the file stems; each now says what the figure shows and how to read it."""
    import re

    from skysense.report import build_report
    from skysense.report.captions import CAPTIONS

    run = _fake_run(tmp_path, True)
    text = build_report(run).read_text()
    stems = sorted(p.stem for p in (run / "plots").glob("*.png"))
    assert set(stems) <= set(CAPTIONS)
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", text, flags=re.S)
    figure_caps = [c for c in captions if c.startswith("Figure ")]
    assert len(figure_caps) == len(stems)
    for cap in figure_caps:
        assert not any(stem in cap for stem in stems), cap
        words = re.sub(r"^Figure \w+\. ", "", cap)
        assert len(words.split()) >= 15 and words.rstrip().endswith("."), cap


def test_report_rebuild_replaces_plots_and_page_together(tmp_path: Path) -> None:
    """skysense report rebuilds a copy of the run and swaps it in: the run keeps its data
    files (hard links, not copies) and never holds new plots beside an old page."""
    from skysense.cli import main

    run = _fake_run(tmp_path, True)
    assert main(["report", str(run)]) == 0
    grid_inode = (run / "grid.npz").stat().st_ino
    first = (run / "report.html").stat().st_mtime_ns
    page_inode = (run / "report.html").stat().st_ino
    assert main(["report", str(run)]) == 0
    assert (run / "report.html").stat().st_mtime_ns >= first
    assert (run / "grid.npz").stat().st_ino == grid_inode  # linked into the copy, not copied
    assert (run / "report.html").stat().st_ino != page_inode  # a new page, swapped in
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_a_run_with_a_wind_gets_the_wind_figure(tmp_path: Path) -> None:
    """Only a run that removed a wind (given or estimated) draws figure W; it shows both
    horizontal components against the true drift."""
    from skysense.formats.run import read_iterations_csv
    from skysense.report import build_report
    from skysense.report.plots import wind_figure

    run = _fake_run(tmp_path, True, wind=True)
    text = build_report(run).read_text()
    assert (run / "plots" / "figw_wind.png").is_file()
    assert text.count("data:image/png;base64,") == 7 and "Figure W." in text
    fig = wind_figure(read_iterations_csv(run / "iterations.csv"))
    north, east = fig.axes
    est, true = east.get_lines()
    np.testing.assert_allclose(est.get_ydata()[[0, 5, 29]], [0.0, 1.5, 3.0])
    np.testing.assert_allclose(true.get_ydata(), 3.0)
    assert north.get_ylabel() == "north [m/s]"
