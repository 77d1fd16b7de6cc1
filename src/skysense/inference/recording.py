"""Bookkeeping of a run: iteration rows scored against the truth, snapshots, memory.

``runner.run_clip`` drives the pipeline; this module turns each Update into an iterations.csv
row (occupied cells inside/outside the truth volumes, outlier bins, distance to the nearest
cloud) and keeps the grid snapshots the report's figures 3a and 11 show and, as data, the
sample frames its pictures are drawn from (``formats.run.FrameView``, views.npz).
"""

from __future__ import annotations

import math
import resource
import sys
from collections.abc import Sequence

import numpy as np

from skysense.formats.clip import Clip
from skysense.formats.run import FrameView, encode_frame
from skysense.inference.pipeline import Pipeline, Update
from skysense.metrics.estimation import cells_vs_truth, nearest_centre_distance, outlier_bins
from skysense.metrics.truth import clip_truth_motion

SNAPSHOT_DISTANCES_M = (12000.0, 8000.0, 4000.0)  #: the paper's figure 11 shows 12 and 8 km
SNAPSHOT_TOLERANCE_M = 1500.0


def current_rss_mb() -> float:
    """This process's resident memory now, MiB (Linux /proc; NaN elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except (OSError, ValueError, IndexError):
        return math.nan


def peak_rss_mb() -> float:
    """This process's peak resident memory, MiB, since it started or since ``reset_peak_rss``.

    Linux's VmHWM, which ``reset_peak_rss`` can reset, so a campaign worker that runs many
    runs reports each run's own peak; ru_maxrss (never reset) where /proc is missing.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20


def reset_peak_rss() -> bool:
    """Restart ``peak_rss_mb`` from the memory in use now (Linux >= 4.0); whether it could."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def iteration_row(
    up: Update,
    pipe: Pipeline,
    lo: np.ndarray | None,
    hi: np.ndarray | None,
    centres: np.ndarray | None,
) -> dict:
    """One iterations.csv row: the update's counts and timings, the occupied cells and, given
    the truth boxes (``lo``, ``hi``: (K, 3) NED corners; ``centres``: (K, 3)), how many are
    inside, the outside cells' distance bins and the distance to the nearest cloud."""
    row: dict = {
        "frame": up.frame,
        "t": up.t,
        "baseline_m": up.baseline_m,
        **up.counts,
        **up.estimates,
        "density": up.density,
        "iteration_ms": up.iteration_ms,
        "segment_ms": up.segment_ms,
        "north_m": float(up.pose.C[0]),
        "east_m": float(up.pose.C[1]),
        "down_m": float(up.pose.C[2]),
    }
    keys, _ = pipe.grid3d.occupied()
    row["occupied_cells"] = len(keys)
    row["occupied_cells_2d"] = len(pipe.grid2d.occupied()[0])
    if lo is not None:
        inside, dist = cells_vs_truth(pipe.grid3d.centres(keys), pipe.config.grid.cell_m, lo, hi)
        row["inside_cells"] = int(inside.sum())
        row["outside_cells"] = int((~inside).sum())
        row.update(outlier_bins(dist[~inside]))
        row["dist_nearest_cloud_m"] = nearest_centre_distance(up.pose.C, centres)
    else:
        row["dist_nearest_cloud_m"] = math.nan
    row["rss_mb"] = current_rss_mb()
    return row


def sample_record(up: Update, pipe: Pipeline) -> dict[str, np.ndarray]:
    """What one sample frame adds to samples.npz (formats.samples): copies, as grids change."""
    return {
        "frame": np.array(up.frame),
        "t": np.array(up.t),
        "camera_ned": up.pose.C.copy(),
        "points": np.asarray(up.points, float).reshape(-1, 3).copy(),
        "keys3d": pipe.grid3d.keys.copy(),
        "p3d": pipe.grid3d.p.copy(),
        "keys2d": pipe.grid2d.keys.copy(),
        "p2d": pipe.grid2d.p.copy(),
    }


def snapshot(pipe: Pipeline, up: Update, label: str, dist: float) -> dict[str, np.ndarray]:
    """The 3D grid's occupied cells and the 2D grid around the aircraft (figure 3a) at one
    sample frame, as arrays for grid.npz (``label`` names it, ``dist``: nearest cloud, m)."""
    keys, p = pipe.grid3d.occupied()
    radar = pipe.radar(up.pose)
    return {
        "label": np.array(label),
        "frame": np.array(up.frame),
        "t": np.array(up.t),
        "dist_m": np.array(dist),
        "C": up.pose.C.copy(),
        "keys3d": keys,
        "p3d": p,
        **radar,
    }


class RunRecorder:
    """Collects a run's iteration rows, skip counts, travelled distance and grid snapshots."""

    def __init__(
        self, pipe: Pipeline, clip: Clip, snapshot_m: Sequence[float], n_frames: int
    ) -> None:
        self.pipe = pipe
        self.rows: list[dict] = []
        self.snaps: list[dict[str, np.ndarray]] = []
        self.skipped = {"metadata": 0, "frame": 0}
        self.lo = self.hi = self.centres = None
        # the scoring's knowledge of how the truth moves (metrics.truth), not the estimator's
        self.motion = clip_truth_motion(clip)
        if clip.truth:
            self.lo = np.stack([c.lo for c in clip.truth])
            self.hi = np.stack([c.hi for c in clip.truth])
            self.centres = np.stack([np.asarray(c.center_ned) for c in clip.truth])
        self.pending = sorted(snapshot_m, reverse=True) if clip.truth else []
        self.thirds = [] if clip.truth else [n_frames // 3, 2 * n_frames // 3]
        self.travelled, self.t_first, self.t_last = 0.0, math.nan, math.nan
        self.c_prev: np.ndarray | None = None
        self.last: Update | None = None
        self.peak_cells, self.peak = 0, None
        self.camera = clip.info.camera
        #: the frames where distance or time snapshots were taken, as data (views.npz)
        self.views: list[FrameView] = []
        #: one record per sample frame (``sample_record``), for samples.npz
        self.samples: list[dict[str, np.ndarray]] = []
        self._last_image: np.ndarray | None = None  # the latest sample frame (for the end view)

    def add(self, i: int, up: Update, missing: bool, image: np.ndarray | None = None) -> None:
        """Record one step's result (``missing``: its frame file does not exist)."""
        if up.skipped:
            self.skipped[up.skip_reason] += 1
        elif missing and up.pose is not None:
            self.skipped["frame"] += (
                1  # a missing file counts even where the pipeline would not read it
            )
        if up.pose is not None and not up.skipped:
            if self.c_prev is not None:
                self.travelled += float(np.linalg.norm(up.pose.C - self.c_prev))
            self.c_prev = up.pose.C.copy()
            self.t_first = up.t if math.isnan(self.t_first) else self.t_first
            self.t_last = up.t
        if up.is_sample:
            self._sample(i, up, image)

    def _view(self, up: Update, image: np.ndarray | None, label: str, dist: float) -> None:
        if image is None or up.pose is None:
            return
        where = f"{dist / 1000:.1f} km to the nearest cloud, " if math.isfinite(dist) else ""
        caption = (
            f"frame {up.frame}: {where}{len(self.pipe.tracks)} tracks, {len(up.points)} new points"
        )
        px = np.zeros((0, 2))
        if len(up.points):
            px, front = up.pose.project(self.camera, np.asarray(up.points, float))
            px = px[front & self.camera.in_image(px)]
        self.views.append(
            FrameView(
                label,
                caption,
                encode_frame(image),
                None if up.mask is None else np.asarray(up.mask, bool).copy(),
                [np.array(tr.obs, np.float32) for tr in self.pipe.tracks],
                px,
            )
        )

    def _sample(self, i: int, up: Update, image: np.ndarray | None = None) -> None:
        true_wind = np.full(3, math.nan)
        if self.lo is None:
            lo, hi, cen = None, None, None
        else:
            shift, vel = self.motion.at(up.t)  # (C, 3) each box's offset and drift velocity
            lo, hi, cen = self.lo + shift, self.hi + shift, self.centres + shift
            if self.motion.stated:  # the nearest cloud's true drift, for the wind estimate
                true_wind = vel[int(np.argmin(np.linalg.norm(cen - up.pose.C, axis=1)))]
        r = iteration_row(up, self.pipe, lo, hi, cen)
        r["true_wind_n"], r["true_wind_e"], r["true_wind_d"] = (float(v) for v in true_wind)
        self.rows.append(r)
        self.samples.append(sample_record(up, self.pipe))
        self.last, self._last_image = up, image
        d = r["dist_nearest_cloud_m"]
        while self.pending and math.isfinite(d) and d <= self.pending[0]:
            target = self.pending.pop(0)
            if d > target - SNAPSHOT_TOLERANCE_M:  # a target the clip starts inside is left out
                self.snaps.append(snapshot(self.pipe, up, f"{d / 1000:.1f} km", d))
                self._view(up, image, f"{d / 1000:.1f} km", d)
        if r["occupied_cells"] > self.peak_cells:
            self.peak_cells, self.peak = (
                r["occupied_cells"],
                snapshot(self.pipe, up, "most occupied cells", d),
            )
        while self.thirds and i >= self.thirds[0]:
            self.thirds.pop(0)
            self.snaps.append(snapshot(self.pipe, up, f"t = {up.t:.0f} s", d))
            self._view(up, image, f"t = {up.t:.0f} s", d)

    def finish(self) -> list[dict[str, np.ndarray]]:
        """The snapshots, with the fullest one and the last one added."""
        if self.peak is not None:
            self.snaps.append(self.peak)
        if self.last is not None:
            d = self.rows[-1]["dist_nearest_cloud_m"]
            self.snaps.append(snapshot(self.pipe, self.last, "end", d))
            self._view(self.last, self._last_image, "end", d)
        return self.snaps

    def speed_ms(self) -> float:
        """Mean speed over the clip, m/s."""
        return (
            self.travelled / (self.t_last - self.t_first)
            if self.t_last > self.t_first
            else math.nan
        )
