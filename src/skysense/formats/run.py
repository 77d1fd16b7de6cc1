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
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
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
VIEWS_FILE = "views.npz"  # what the report draws views/*.jpg from (``FrameView``)
VIEWS_DIR = "views"  # sample frames with mask outline, tracks and new points (JPEG, report)
VIEW_JPEG_QUALITY = 90  #: the frame's quality in views.npz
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
    "held_drift",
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


@dataclass(frozen=True)
class FrameView:
    """One sample frame's picture as data; the report draws it into ``views/NN_label.jpg``.

    Attributes:
        label: the snapshot it was taken at ("8.0 km", "t = 12 s", "end"); names the file.
        caption: the line written in the picture's top-left corner.
        jpeg: the frame (gray or BGR) as JPEG bytes (``encode_frame``).
        mask: the HxW bool cloud mask the pipeline used, or None.
        tracks: per live track its (V, N, 2) float32 raw pixel path, oldest view first.
        points_px: (M, 2) pixels of this frame's triangulated points, those in front of the
            camera and inside the image.
    """

    label: str
    caption: str
    jpeg: bytes
    mask: np.ndarray | None
    tracks: list[np.ndarray]
    points_px: np.ndarray

    def image(self) -> np.ndarray:
        """The frame, decoded (HxW or HxWx3 uint8).

        Raises:
            ValueError: the bytes are not an image.
        """
        img = cv2.imdecode(np.frombuffer(self.jpeg, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"view {self.label!r}: its frame is not a JPEG")
        return img


def encode_frame(image: np.ndarray, quality: int = VIEW_JPEG_QUALITY) -> bytes:
    """A frame (gray, BGR or BGRA) as JPEG bytes for ``FrameView.jpeg``."""
    img = image if image.ndim == 2 else np.ascontiguousarray(image[..., :3])
    ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"cannot encode a frame of shape {image.shape} as JPEG")
    return data.tobytes()


def views_arrays(views: Sequence[FrameView]) -> dict[str, np.ndarray]:
    """The arrays of views.npz: ``n_views`` and per view ``view{i}_*`` (ragged tracks flat)."""
    out: dict[str, np.ndarray] = {"n_views": np.array(len(views), np.int64)}
    for i, v in enumerate(views):
        mask = np.zeros((0, 0), bool) if v.mask is None else np.asarray(v.mask, bool)
        tracks = [np.asarray(t, np.float32).reshape(t.shape[0], -1, 2) for t in v.tracks]
        flat = [t.reshape(-1, 2) for t in tracks]
        out[f"view{i}_label"] = np.array(v.label)
        out[f"view{i}_caption"] = np.array(v.caption)
        out[f"view{i}_jpeg"] = np.frombuffer(v.jpeg, np.uint8)
        out[f"view{i}_mask_shape"] = np.array(mask.shape, np.int64)
        out[f"view{i}_mask_bits"] = np.packbits(mask.ravel())
        out[f"view{i}_track_shape"] = np.array([t.shape[:2] for t in tracks], np.int64)
        out[f"view{i}_track_px"] = np.concatenate(flat) if flat else np.zeros((0, 2), np.float32)
        out[f"view{i}_points_px"] = np.asarray(v.points_px, np.float64).reshape(-1, 2)
    return out


def write_views_npz(path: str | Path, views: Sequence[FrameView]) -> None:
    """Write views.npz (aside, then into place)."""
    write_npz_atomic(path, views_arrays(views))


def _view_from(z: Mapping[str, np.ndarray], i: int) -> FrameView:
    pre = f"view{i}_"
    h, w = (int(n) for n in z[pre + "mask_shape"])
    mask = None
    if h * w:
        bits = z[pre + "mask_bits"]
        if bits.shape != (-(-h * w // 8),):
            raise ValueError(f"view {i}: {bits.shape[0]} mask bytes for a {h}x{w} mask")
        mask = np.unpackbits(bits, count=h * w).reshape(h, w).astype(bool)
    shapes, flat = z[pre + "track_shape"].reshape(-1, 2), z[pre + "track_px"].reshape(-1, 2)
    ends = np.cumsum([0, *(int(a) * int(b) for a, b in shapes)])
    if ends[-1] != len(flat):
        raise ValueError(f"view {i}: {len(flat)} track pixels, the shapes say {ends[-1]}")
    tracks = [
        flat[ends[k] : ends[k + 1]].astype(np.float32).reshape(int(a), int(b), 2)
        for k, (a, b) in enumerate(shapes)
    ]
    view = FrameView(
        str(z[pre + "label"][()]),
        str(z[pre + "caption"][()]),
        z[pre + "jpeg"].astype(np.uint8).tobytes(),
        mask,
        tracks,
        z[pre + "points_px"].astype(np.float64).reshape(-1, 2),
    )
    view.image()  # a frame that does not decode is a broken file, said here
    return view


def read_views_npz(path: str | Path) -> list[FrameView]:
    """Read views.npz back.

    Raises:
        DataError: the file is missing, unreadable or not a views file (one line).
    """
    p = Path(path)
    if not p.is_file():
        raise DataError("missing: the run predates views.npz; rerun skysense run", p)
    try:
        with np.load(p, allow_pickle=False) as npz:
            z = {k: npz[k] for k in npz.files}
        return [_view_from(z, i) for i in range(int(z["n_views"]))]
    except (OSError, EOFError, zipfile.BadZipFile, LookupError, TypeError, ValueError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise DataError(f"not a views file ({why}); rerun skysense run", p) from exc
