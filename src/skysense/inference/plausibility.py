"""Plausibility of triangulated points (paper section 2.3.6).

A point goes when its reprojection error exceeds the threshold in any view (10 px in the
paper's simulation, 100 px for its flight data), when it lies behind any of its cameras,
when it projects outside the current image, or when it is farther than 20 km from the
current camera. The reprojection test and the other three are counted apart, as the paper's
figure 9 does (``lost_reprojection``, ``lost_implausible``). Where the ground's height is known,
a point too close above it (or below it) goes too, counted as implausible: no cloud the
avoidance unit must steer around sits on the ground, but a segmenter's false positive there
does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin, ned_to_geodetic
from skysense.geometry.pose import Pose
from skysense.inference.config import PlausibilityConfig
from skysense.inference.triangulation import project_points


@dataclass(frozen=True)
class PlausibilityResult:
    """Why each point failed; ``keep`` is the points that passed every test."""

    bad_reprojection: np.ndarray
    behind: np.ndarray
    outside_image: np.ndarray
    too_far: np.ndarray
    not_finite: np.ndarray
    too_low: np.ndarray | None = None  #: None: no terrain given, nothing tested

    @property
    def implausible(self) -> np.ndarray:
        """Failed a geometric test (but not only the reprojection test)."""
        return (self._geometric() | self._low()) & ~self.bad_reprojection

    @property
    def keep(self) -> np.ndarray:
        """Passed every test."""
        return ~(self.bad_reprojection | self._geometric() | self._low())

    def _geometric(self) -> np.ndarray:
        return self.behind | self.outside_image | self.too_far | self.not_finite

    def _low(self) -> np.ndarray:
        return np.zeros_like(self.behind) if self.too_low is None else self.too_low


def check_points(
    P: np.ndarray,
    x: np.ndarray,
    X_local: np.ndarray,
    X_ned: np.ndarray,
    current: Pose,
    camera: Camera,
    cfg: PlausibilityConfig,
    floor_alt_m: float | None = None,
    origin: GeoOrigin | None = None,
) -> PlausibilityResult:
    """Test triangulated points.

    Args:
        P: (V, 3, 4) projection matrices of the track's views (frame of ``X_local``).
        x: (V, N, 2) undistorted observations.
        X_local: (N, 3) points in the frame of ``P``.
        X_ned: (N, 3) the same points in NED.
        current: the current sample frame's pose.
        camera: intrinsics, for the image bounds and the distorted projection.
        cfg: thresholds.
        floor_alt_m: the lowest plausible height (m, the origin's datum): the terrain plus
            ``cfg.min_height_above_terrain_m``; None: not tested.
        origin: the NED frame's geodetic origin (needed with ``floor_alt_m``).

    Returns:
        The per-point reasons (a point failing the reprojection test is counted there only).
    """
    finite = np.all(np.isfinite(X_local), axis=1) & np.all(np.isfinite(X_ned), axis=1)
    Xl = np.where(finite[:, None], X_local, 0.0)
    uv, depth = project_points(P, Xl)
    err = np.linalg.norm(uv - x, axis=2).max(axis=0) if len(P) else np.zeros(len(Xl))
    behind = np.any(depth <= 0, axis=0) & finite
    Xn = np.where(finite[:, None], X_ned, current.C)
    px, front = current.project(camera, Xn)
    outside = finite & ~behind & ~(front & camera.in_image(px))
    far = finite & (np.linalg.norm(Xn - current.C, axis=1) > cfg.max_range_m)
    bad_reproj = finite & (err > cfg.max_reprojection_px)
    low = None
    if floor_alt_m is not None:
        if origin is None:
            raise ValueError("check_points: floor_alt_m needs the origin")
        _, _, alt = ned_to_geodetic(Xn, origin)  # the Earth's curvature counts at 15 km
        low = finite & (np.asarray(alt) < floor_alt_m)
    return PlausibilityResult(bad_reproj, behind, outside, far, ~finite, low)
