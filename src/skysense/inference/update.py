"""What one ``Pipeline.step`` returns: the iteration's counters, estimates and results.

The counters and estimates are named as iterations.csv names them (DESIGN.md "Runs"), so the
recorder writes them as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skysense.geometry.pose import Pose
from skysense.inference.grid import OccupancyGrid

#: the counters of one iteration, named as iterations.csv names them (DESIGN.md "Runs").
COUNT_KEYS = (
    "features_detected",
    "features_tracked",
    "features",
    "segmented_px",
    "lost_untrackable",
    "lost_contour",
    "held_mask_px",
    "kept_by_mask_hold",
    "lost_duplicate",
    "lost_ransac",
    "lost_reprojection",
    "lost_implausible",
    "held_angle",
    "held_drift",
    "lost_cluster",
    "points_triangulated",
    "tracks",
)
#: the flight-condition estimates of one iteration (NaN where the part is off).
ESTIMATE_KEYS = (
    "wind_n_ms",
    "wind_e_ms",
    "wind_d_ms",
    "wind_sigma_ms",
    "wind_updates",
    "wind_ms",
    "adjust_ms",
    "adjust_cost_ratio",
    "adjust_views",
    "time_offset_s",
)


@dataclass
class Update:
    """What one ``Pipeline.step`` produced.

    Attributes:
        frame: the meta row's frame number.
        t: its timestamp, seconds.
        is_sample: whether the frame was a sample frame (only then are counts and grids new).
        skipped: the frame could not be used (``skip_reason``: ``metadata`` or ``frame``).
        sample_index: running number of the sample frame (−1 if none).
        pose: the camera pose, or None when the metadata were unusable.
        baseline_m: camera travel since the previous sample frame (0 for the first).
        counts: ``COUNT_KEYS`` → int.
        estimates: ``ESTIMATE_KEYS`` → float: the wind removed (given or estimated) and the
            sliding-window adjustment's figures.
        points: (N, 3) NED points that entered the grids this iteration.
        grid2d, grid3d: the live grids (not copies).
        mask: the HxW bool cloud mask of a sample frame (the segmenter's or the given one).
        segment_ms, iteration_ms: timings of the sample frame.
    """

    frame: int
    t: float
    is_sample: bool = False
    skipped: bool = False
    skip_reason: str = ""
    sample_index: int = -1
    pose: Pose | None = None
    baseline_m: float = 0.0
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNT_KEYS, 0))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    grid2d: OccupancyGrid | None = None
    grid3d: OccupancyGrid | None = None
    mask: np.ndarray | None = None
    segment_ms: float = 0.0
    iteration_ms: float = 0.0
    estimates: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(ESTIMATE_KEYS, math.nan)
    )

    @property
    def density(self) -> float:
        """Features per segmented pixel (the paper's figure 8)."""
        px = self.counts["segmented_px"]
        return self.counts["features"] / px if px else 0.0
