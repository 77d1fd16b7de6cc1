"""Drive a ``Pipeline`` over a clip and write the run folder (DESIGN.md "Runs").

This is the file side of ``skysense run``: it reads frames and masks only when the pipeline
wants them (sample frames), scores the grid against ``truth.yaml`` when the clip has one,
keeps snapshots of the grids at chosen distances for the figures, and writes
``config.yaml``, ``iterations.csv``, ``metrics.json``, ``grid.npz``, ``grid.bt``/``grid.ot``,
``samples.npz`` and ``views.npz``. Plots, the frame pictures and the page are the report's job
(``skysense.report``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skysense.core.config import dump_config
from skysense.core.errors import DataError
from skysense.core.files import (
    check_replaceable,
    staged_folder,
    write_text_atomic,
)
from skysense.core.progress import progress_bar
from skysense.formats.clip import Clip, clip_terrain_alt_m, clip_time_origin_ns
from skysense.formats.run import (
    CONFIG_FILE,
    GRID_FILE,
    ITERATIONS_FILE,
    METRICS_FILE,
    OCTOMAP_BT,
    OCTOMAP_OT,
    SAMPLES_FILE,
    VIEWS_FILE,
    iterations_csv_text,
    write_metrics_json,
    write_npz_atomic,
    write_views_npz,
)
from skysense.formats.samples import write_samples_npz
from skysense.formats.segmentation import Segmentation
from skysense.geometry import KNOT_MS
from skysense.inference.config import PipelineConfig
from skysense.inference.critical import critical_distance
from skysense.inference.grid import write_octomap
from skysense.inference.pipeline import Pipeline
from skysense.inference.recording import SNAPSHOT_DISTANCES_M, RunRecorder, peak_rss_mb
from skysense.metrics.estimation import (
    estimation_summary,
)

LEGAL_DISTANCE_M = 1500.0  #: the paper's minimum horizontal distance to clouds (section 2.1.1)


@dataclass
class RunResult:
    """What ``run_clip`` wrote and measured."""

    out: Path
    metrics: dict
    rows: list[dict] = field(default_factory=list)


def preflight(
    clip: Clip, segmenter: Callable[[np.ndarray], Segmentation] | None, mask_source: str
) -> None:
    """Fail before the run on what cannot work: no masks for ``truth``, a model that rejects frames.

    Raises:
        DataError: ``--mask-source truth`` on a clip without masks.
        ModelFormatError: (from the segmenter) a model whose channels do not fit the frames.
    """
    if mask_source == "truth" and not clip.has_masks:
        raise DataError(
            "--mask-source truth needs the clip's masks/ folder, which is missing", clip.root
        )
    if segmenter is not None and clip.meta:
        # a model that cannot take these frames raises here, before the run
        _check_model_output(segmenter(clip.read_frame(int(clip.meta[0]["frame"]))), clip)


def _check_model_output(seg: Segmentation, clip: Clip) -> None:
    """Refuse a segmenter whose mask does not have the frame's size (e.g. a resizing model)."""
    cam = clip.info.camera
    h, w = seg.cloud_mask.shape[:2]
    if (w, h) != (cam.width, cam.height):
        raise DataError(f"the segmenter returned a {w}x{h} mask for a {cam.width}x{cam.height} "
                        "frame", clip.frame_path(int(clip.meta[0]["frame"])))


def run_clip(
    clip: Clip,
    out: str | Path,
    config: PipelineConfig,
    segmenter: Callable[[np.ndarray], Segmentation] | None = None,
    mask_source: str = "model",
    show_progress: bool = True,
    snapshot_m: Sequence[float] = SNAPSHOT_DISTANCES_M,
    rng: np.random.Generator | None = None,
    max_frames: int | None = None,
    finish: Callable[[Path], object] | None = None,
) -> RunResult:
    """Run the pipeline over a clip and write the run folder, whole.

    The folder is built aside (``core.files.staged_folder``) and swapped in at the end, so
    ``out`` holds the earlier run or the new one at every moment, never a mix, and a failed
    run leaves nothing behind.

    Args:
        clip: the opened clip (``read_clip``).
        out: the run folder: missing, empty, or an earlier run (anything else is refused).
        config: the pipeline configuration.
        segmenter: the model (``mask_source="model"``).
        mask_source: ``"model"`` or ``"truth"`` (the clip's masks/ instead of a model).
        show_progress: a tqdm bar on stderr.
        snapshot_m: distances to the nearest cloud at which grid snapshots are kept.
        rng: seeds RANSAC.
        max_frames: stop after this many frames (None: all).
        finish: called with the staging folder once the run's files are in it, before the
            swap (``skysense run`` builds the report there).

    Returns:
        The metrics and rows written.
    """
    if mask_source not in ("model", "truth"):
        raise DataError(f"mask source must be 'model' or 'truth', got {mask_source!r}")
    if mask_source == "model" and segmenter is None:
        raise DataError("a model is needed unless the mask source is 'truth'")
    out = Path(out)
    check_replaceable(out, METRICS_FILE, "run")
    preflight(clip, segmenter if mask_source == "model" else None, mask_source)
    with staged_folder(out, METRICS_FILE, "run") as staged:
        metrics, rows = _run_into(staged, clip, config, segmenter, mask_source, show_progress,
                                  snapshot_m, rng, max_frames)
        if finish is not None:
            finish(staged)
    return RunResult(out, metrics, rows)


def _run_into(
    out: Path,
    clip: Clip,
    config: PipelineConfig,
    segmenter: Callable[[np.ndarray], Segmentation] | None,
    mask_source: str,
    show_progress: bool,
    snapshot_m: Sequence[float],
    rng: np.random.Generator | None,
    max_frames: int | None,
) -> tuple[dict, list[dict]]:
    """The run itself, writing into the (staging) folder ``out``."""
    info = clip.info
    pipe = Pipeline(
        config,
        segmenter if mask_source == "model" else None,
        info.camera,
        origin=info.origin,
        lever_arm=np.asarray(info.lever_arm_body),
        rng=rng if rng is not None else np.random.default_rng(0),
        nav_accuracy=info.nav_accuracy,
        terrain_alt_m=clip_terrain_alt_m(clip),
    )
    meta = clip.meta if max_frames is None else clip.meta[:max_frames]
    rec = RunRecorder(pipe, clip, snapshot_m, len(meta))
    bar = progress_bar(len(meta), "run", "frame") if show_progress else None
    for i, row in enumerate(meta):
        image, mask, missing = _load_inputs(clip, pipe, row, mask_source)
        up = pipe.step(image, row, mask)
        rec.add(i, up, missing, image)
        if bar is not None:
            bar.update(1)
            if up.is_sample:
                d = rec.rows[-1]["dist_nearest_cloud_m"]
                bar.set_postfix(
                    samples=len(rec.rows),
                    dist_km=f"{d / 1000:.1f}" if math.isfinite(d) else "-",
                    it_ms=f"{up.iteration_ms:.0f}",
                    refresh=False,
                )
    if bar is not None:
        bar.close()
    snaps = rec.finish()
    metrics = _metrics(rec.rows, len(meta), rec.skipped, rec.speed_ms(), rec.lo is not None)
    _write(
        out, config, rec.rows, metrics, pipe, snaps, None if rec.lo is None else (rec.lo, rec.hi)
    )
    write_views_npz(out / VIEWS_FILE, rec.views)
    write_samples_npz(
        out / SAMPLES_FILE,
        rec.samples,
        origin=(info.origin.lat, info.origin.lon, info.origin.alt),
        time_origin_ns=clip_time_origin_ns(clip),
        cell_m=config.grid.cell_m,
        occupied=config.grid.occupied,
    )
    return metrics, rec.rows


def _load_inputs(
    clip: Clip, pipe: Pipeline, row: dict, mask_source: str
) -> tuple[np.ndarray | None, np.ndarray | None, bool]:
    """The frame (and truth mask) if the pipeline wants this row; whether its file is missing."""
    frame = int(row["frame"])
    if not pipe.wants_frame(row):
        return None, None, False
    image = clip.read_frame(frame)  # read_clip has checked it exists, at the camera's size
    if mask_source != "truth":
        return image, None, False
    mask = clip.read_mask(frame)
    if mask is None:  # a frame without its mask cannot be used with --mask-source truth
        return None, None, False
    return image, mask, False


def _metrics(
    rows: list[dict], frames: int, skipped: dict[str, int], speed_ms: float, has_truth: bool
) -> dict:
    it = np.array([r["iteration_ms"] for r in rows], float)
    times = np.array([r["t"] for r in rows], float)
    gap_ms = float(np.median(np.diff(times)) * 1e3) if len(times) > 1 else math.nan
    speed_kt = speed_ms / KNOT_MS if math.isfinite(speed_ms) else math.nan
    # The paper's requirement (2.5 km at 70 kt, 5.17 km at 250 kt) includes a 1.5 km legal
    # minimum distance to clouds; the figure without it is kept beside.
    ok = math.isfinite(speed_kt)
    crit = critical_distance(speed_kt, legal_distance_m=LEGAL_DISTANCE_M) if ok else None
    crit_nolegal = critical_distance(speed_kt) if ok else None
    m = {
        "frames": frames,
        "frames_skipped": sum(skipped.values()),
        "frames_skipped_metadata": skipped["metadata"],
        "frames_skipped_image": skipped["frame"],
        "sample_frames": len(rows),
        "iteration_ms_median": float(np.median(it)) if len(it) else None,
        "iteration_ms_p95": float(np.percentile(it, 95)) if len(it) else None,
        "sample_interval_ms_median": gap_ms,
        "realtime_factor": float(np.median(it)) / gap_ms
        if len(it) and math.isfinite(gap_ms)
        else None,
        "peak_rss_mb": peak_rss_mb(),
        "speed_kt": speed_kt,
        "critical_distance_m": crit,
        "critical_distance_no_legal_m": crit_nolegal,
        "legal_distance_m": LEGAL_DISTANCE_M,
        "has_truth": has_truth,
    }
    if has_truth:
        m.update(estimation_summary(rows, crit))
    else:
        m.update(estimation_summary([], None))
    return m


def _write(
    out: Path,
    config: PipelineConfig,
    rows: list[dict],
    metrics: dict,
    pipe: Pipeline,
    snaps: list[dict[str, np.ndarray]],
    truth_boxes: tuple[np.ndarray, np.ndarray] | None,
) -> None:
    write_text_atomic(out / CONFIG_FILE, dump_config(config))
    write_text_atomic(out / ITERATIONS_FILE, iterations_csv_text(rows))
    arrays: dict[str, np.ndarray] = {
        "cell_m": np.array(config.grid.cell_m),
        "occupied_threshold": np.array(config.grid.occupied),
        "keys3d": pipe.grid3d.keys,
        "p3d": pipe.grid3d.p,
        "keys2d": pipe.grid2d.keys,
        "p2d": pipe.grid2d.p,
        "n_snapshots": np.array(len(snaps)),
    }
    for i, s in enumerate(snaps):
        arrays.update({f"snap{i}_{k}": v for k, v in s.items()})
    if truth_boxes is not None:
        arrays["truth_lo"], arrays["truth_hi"] = truth_boxes
    write_npz_atomic(out / GRID_FILE, arrays)
    # straight into the staging folder: the whole run is swapped in at the end
    write_octomap(pipe.grid3d.keys, pipe.grid3d.p, config.grid.cell_m, str(out / OCTOMAP_BT),
                  str(out / OCTOMAP_OT))
    write_metrics_json(out / METRICS_FILE, metrics)
