"""What the camera could see: the test behind "decay only where the camera could see" and
the field of view of the 2D display."""

from __future__ import annotations

import math

import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose


def heading(pose: Pose) -> float:
    """The optical axis's azimuth in the (north, east) plane, radians."""
    ax = pose.optical_axis
    return float(math.atan2(ax[1], ax[0]))


def visible_3d(centres: np.ndarray, pose: Pose, camera: Camera, max_range_m: float) -> np.ndarray:
    """Which NED points (M, 3) the camera sees: in front, inside the image, within range."""
    c = np.asarray(centres, float)
    px, front = pose.project(camera, c)
    near = np.linalg.norm(c - pose.C, axis=1) <= max_range_m
    return front & camera.in_image(px) & near


def visible_2d(
    centres_ne: np.ndarray, pose: Pose, camera: Camera, max_range_m: float
) -> np.ndarray:
    """Which (north, east) cells (M, 2) lie in the horizontal field of view and within range."""
    d = np.asarray(centres_ne, float) - pose.C[:2]
    az = np.arctan2(d[:, 1], d[:, 0])
    daz = np.angle(np.exp(1j * (az - heading(pose))))
    hfov = math.radians(camera.fov_deg[0])
    return (np.abs(daz) <= hfov / 2.0) & (np.hypot(d[:, 0], d[:, 1]) <= max_range_m)
