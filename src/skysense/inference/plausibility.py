"""Plausibility of triangulated points (paper section 2.3.6).

A point goes when its reprojection error exceeds the threshold in any view (10 px in the
paper's simulation, 100 px for its flight data), when it lies behind any of its cameras,
when it projects outside the current image, or when it is farther than 20 km from the
current camera. The reprojection test and the other three are counted apart, as the paper's
figure 9 does (``lost_reprojection``, ``lost_implausible``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skysense.geometry.camera import Camera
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

    @property
    def implausible(self) -> np.ndarray:
        """Failed a geometric test (but not only the reprojection test)."""
        return (
            self.behind | self.outside_image | self.too_far | self.not_finite
        ) & ~self.bad_reprojection

    @property
    def keep(self) -> np.ndarray:
        """Passed every test."""
        return ~(
            self.bad_reprojection
            | self.behind
            | self.outside_image
            | self.too_far
            | self.not_finite
        )


def check_points(
    P: np.ndarray,
    x: np.ndarray,
    X_local: np.ndarray,
    X_ned: np.ndarray,
    current: Pose,
    camera: Camera,
    cfg: PlausibilityConfig,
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
    return PlausibilityResult(bad_reproj, behind, outside, far, ~finite)
