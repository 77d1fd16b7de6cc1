"""Feature tracks across sample frames and their Lucas–Kanade following (paper section 2.3.3).

A track starts at one sample frame with the features detected there and collects one view per
later sample frame. Every view of a track holds the same features in the same order; a feature
that is lost in any stage is removed from all its views. A track ends when it has
``max_frames_per_track`` views or no features left; at most ``max_tracks`` live at once, so
memory is bounded by ``max_tracks · max_frames_per_track · max_per_frame`` pixel pairs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from skysense.geometry.pose import Pose
from skysense.inference.config import TrackingConfig


@dataclass
class Track:
    """One feature track.

    Attributes:
        track_id: a running number, older tracks have smaller ids.
        samples: the sample-frame index of each view.
        poses: the camera pose of each view.
        times: the timestamp of each view, seconds.
        obs: (V, N, 2) float32 raw (distorted) pixel positions of N features in V views.
    """

    track_id: int
    samples: list[int] = field(default_factory=list)
    poses: list[Pose] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    obs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2), np.float32))

    @classmethod
    def start(cls, track_id: int, sample: int, pose: Pose, t: float, points: np.ndarray) -> Track:
        """A new track with one view holding ``points`` (N, 2)."""
        pts = np.asarray(points, np.float32).reshape(1, -1, 2)
        return cls(track_id, [sample], [pose], [float(t)], pts)

    @property
    def n_features(self) -> int:
        """How many features the track still holds."""
        return int(self.obs.shape[1])

    @property
    def n_views(self) -> int:
        """How many sample frames the track has seen."""
        return int(self.obs.shape[0])

    @property
    def last(self) -> np.ndarray:
        """(N, 2) positions in the latest view."""
        return self.obs[-1]

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the features where ``keep`` (N,) is true, in every view."""
        self.obs = self.obs[:, np.asarray(keep, bool)]

    def add_view(self, sample: int, pose: Pose, t: float, points: np.ndarray) -> None:
        """Append a view; ``points`` (N, 2) must follow the current feature order."""
        pts = np.asarray(points, np.float32).reshape(1, self.n_features, 2)
        self.obs = np.concatenate([self.obs, pts], axis=0)
        self.samples.append(sample)
        self.poses.append(pose)
        self.times.append(float(t))


def stack_last(tracks: list[Track]) -> tuple[np.ndarray, np.ndarray]:
    """The tracks' latest positions pooled, (N, 2) float32, and each one's track id (N,)."""
    pts = [np.zeros((0, 2), np.float32), *(t.last for t in tracks)]
    owner = [np.zeros(0, np.int64), *(np.full(t.n_features, t.track_id) for t in tracks)]
    return np.concatenate(pts), np.concatenate(owner)


def lk_follow(
    prev_gray: np.ndarray, cur_gray: np.ndarray, points: np.ndarray, cfg: TrackingConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Follow points from one frame into the next with pyramidal Lucas–Kanade.

    Args:
        prev_gray: the earlier sample frame, HxW uint8.
        cur_gray: the current sample frame, HxW uint8.
        points: (N, 2) positions in ``prev_gray``.
        cfg: window, pyramid levels and the optional forward–backward threshold.

    Returns:
        (N, 2) float32 positions in ``cur_gray`` and an (N,) bool mask of features found
        (LK status, inside the image, and within ``forward_backward_px`` when that is > 0).
    """
    pts = np.asarray(points, np.float32).reshape(-1, 1, 2)
    n = len(pts)
    if n == 0:
        return np.zeros((0, 2), np.float32), np.zeros(0, bool)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, cfg.lk_iterations, 0.01)
    win = (cfg.lk_window_px, cfg.lk_window_px)
    nxt, status, _ = cv2.calcOpticalFlowPyrLK(
        prev_gray, cur_gray, pts, None, winSize=win, maxLevel=cfg.lk_levels, criteria=criteria
    )
    ok = status.reshape(-1).astype(bool)
    nxt = nxt.reshape(-1, 2)
    h, w = cur_gray.shape[:2]
    ok &= (nxt[:, 0] >= 0) & (nxt[:, 0] <= w - 1) & (nxt[:, 1] >= 0) & (nxt[:, 1] <= h - 1)
    ok &= np.all(np.isfinite(nxt), axis=1)
    if cfg.forward_backward_px > 0 and ok.any():
        back, st2, _ = cv2.calcOpticalFlowPyrLK(
            cur_gray,
            prev_gray,
            nxt.reshape(-1, 1, 2),
            None,
            winSize=win,
            maxLevel=cfg.lk_levels,
            criteria=criteria,
        )
        err = np.linalg.norm(back.reshape(-1, 2) - pts.reshape(-1, 2), axis=1)
        ok &= st2.reshape(-1).astype(bool) & (err <= cfg.forward_backward_px)
    return nxt.astype(np.float32), ok


def prune_tracks(tracks: list[Track], cfg: TrackingConfig) -> list[Track]:
    """Drop empty and full tracks (full ones were just triangulated with all their views)."""
    return [t for t in tracks if t.n_features > 0 and t.n_views < cfg.max_frames_per_track]


def duplicate_mask(points: np.ndarray, owner: np.ndarray, radius_px: float) -> np.ndarray:
    """Which features duplicate one of an older track within ``radius_px`` in the current view.

    Args:
        points: (N, 2) current positions of features pooled over tracks.
        owner: (N,) track id of each feature; smaller is older and wins.
        radius_px: the merge radius.

    Returns:
        (N,) bool, true for the features to drop (a newer track's copy of an older feature).
    """
    n = len(points)
    drop = np.zeros(n, bool)
    if n < 2 or radius_px <= 0:
        return drop
    from scipy.spatial import cKDTree  # scipy comes with scikit-learn

    pairs = cKDTree(np.asarray(points, float)).query_pairs(radius_px, output_type="ndarray")
    if len(pairs) == 0:
        return drop
    a, b = pairs[:, 0], pairs[:, 1]
    cross = owner[a] != owner[b]
    a, b = a[cross], b[cross]
    newer = np.where(owner[a] > owner[b], a, b)
    drop[newer] = True
    return drop
