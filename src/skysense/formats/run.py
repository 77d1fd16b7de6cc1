"""The run folder of ``skysense run`` (DESIGN.md "Runs") as code: file names, columns, I/O.

Every file is written aside and moved into place (``core.files``), and the whole folder is
staged and swapped in by ``inference.runner``, so an interrupted run never leaves half a file
or a mix of two runs; ``skysense report`` can rebuild the plots and page from these files.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.core.files import write_json_atomic, write_via

CONFIG_FILE = "config.yaml"
ITERATIONS_FILE = "iterations.csv"
METRICS_FILE = "metrics.json"
GRID_FILE = "grid.npz"
SAMPLES_FILE = "samples.npz"  # per sample frame: new points, both grids (formats.samples)
OCTOMAP_BT = "grid.bt"
OCTOMAP_OT = "grid.ot"
PLOTS_DIR = "plots"
VIEWS_DIR = "views"  # sample frames with mask outline, tracks and new points (JPEG)
REPORT_FILE = "report.html"

#: iterations.csv: one row per sample frame, these columns first (DESIGN.md), extras after.
ITERATION_COLUMNS = (
    "frame",
    "t",
    "baseline_m",
    "dist_nearest_cloud_m",
    "features_detected",
    "features_tracked",
    "features",
    "segmented_px",
    "density",
    "lost_untrackable",
    "lost_contour",
    "lost_ransac",
    "lost_reprojection",
    "lost_implausible",
    "lost_cluster",
    "points_triangulated",
    "occupied_cells",
    "inside_cells",
    "outside_cells",
    "outlier_0_250",
    "outlier_251_500",
    "outlier_501_1000",
    "outlier_1001_2000",
    "outlier_2001_5000",
    "outlier_gt_5000",
    "iteration_ms",
    "segment_ms",
    # beyond DESIGN.md's list: the improvements' own counters and the track count
    "lost_duplicate",
    "held_angle",
    "held_mask_px",
    "kept_by_mask_hold",
    "tracks",
    "occupied_cells_2d",
    "north_m",
    "east_m",
    "down_m",
    "rss_mb",
    # flight conditions (issue 12): the wind removed this iteration (given or estimated, NED
    # m/s) and its 1-sigma, the clouds' true drift where the clip says (metrics.truth), and
    # the sliding-window adjustment's time, cost ratio and time-offset estimate
    "wind_n_ms",
    "wind_e_ms",
    "wind_d_ms",
    "wind_sigma_ms",
    "wind_updates",
    "true_wind_n",
    "true_wind_e",
    "true_wind_d",
    "wind_ms",
    "adjust_ms",
    "adjust_cost_ratio",
    "adjust_views",
    "time_offset_s",
)

#: metrics.json: the keys every run writes (truth keys are null without truth.yaml).
METRICS_KEYS = (
    "frames",
    "frames_skipped",
    "sample_frames",
    "first_inside_m",
    "inside_share_lt7km",
    "inside_share_gt11km",
    "outliers_gt1km_share",
    "iteration_ms_median",
    "iteration_ms_p95",
    "realtime_factor",
    "peak_rss_mb",
    "critical_distance_m",
    "margin_m",
)


def iterations_csv_text(rows: Sequence[Mapping[str, object]]) -> str:
    """The text of iterations.csv for ``rows`` (missing values written empty)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ITERATION_COLUMNS)
    for r in rows:
        vals = []
        for c in ITERATION_COLUMNS:
            v = r.get(c, "")
            if isinstance(v, float):
                v = "" if not math.isfinite(v) else f"{v:.6g}"
            vals.append(v)
        w.writerow(vals)
    return buf.getvalue()


def read_iterations_csv(path: str | Path) -> list[dict[str, float]]:
    """Read iterations.csv back: every column as float (NaN where empty)."""
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in ("frame", "t") if c not in (reader.fieldnames or [])]
            if missing:
                raise DataError(f"missing columns {missing}", p)
            return [
                {k: (float(v) if v not in ("", None) else math.nan) for k, v in row.items() if k}
                for row in reader
            ]
    except OSError as exc:
        raise DataError(f"cannot read: {exc}", p) from exc
    except ValueError as exc:
        raise DataError(f"not a number: {exc}", p) from exc


def write_metrics_json(path: str | Path, metrics: Mapping[str, object]) -> None:
    """Write metrics.json (NaN and inf become null; every ``METRICS_KEYS`` key present)."""
    data = {k: None for k in METRICS_KEYS}
    data.update(metrics)
    write_json_atomic(path, data)


def read_metrics_json(path: str | Path) -> dict:
    """Read metrics.json."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read metrics: {exc}", p) from exc


def write_npz_atomic(path: str | Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Write a compressed .npz aside and move it into place."""
    write_via(path, lambda tmp: np.savez_compressed(
        tmp, **{k: np.asarray(v) for k, v in arrays.items()}), ".npz")


def read_grid_npz(path: str | Path) -> dict[str, np.ndarray]:
    """Read grid.npz into a dict of arrays."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read grid: {exc}", p) from exc
