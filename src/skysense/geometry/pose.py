"""A camera's pose at one instant, in the local NED frame, and its construction from metadata."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from skysense.core.checks import check_shape
from skysense.geometry.camera import Camera
from skysense.geometry.frames import body_to_ned, camera_to_ned
from skysense.geometry.geodesy import GeoOrigin, geodetic_to_ned

#: meta.csv columns that define a pose (DESIGN.md "Clips").
POSE_COLUMNS = ("lat", "lon", "alt", "roll", "pitch", "yaw", "pan", "tilt", "gimbal_roll")


@dataclass(frozen=True)
class Pose:
    """Camera orientation ``R_nc`` (camera -> NED) and centre ``C`` (NED, metres)."""

    R_nc: np.ndarray
    C: np.ndarray

    def __post_init__(self) -> None:
        check_shape(np.asarray(self.R_nc), [3, 3], "R_nc")
        check_shape(np.asarray(self.C), [3], "C")

    @classmethod
    def from_attitude(
        cls,
        position_ned: np.ndarray,
        roll: float,
        pitch: float,
        yaw: float,
        pan: float = 0.0,
        tilt: float = 0.0,
        gimbal_roll: float = 0.0,
        lever_arm_body: np.ndarray | None = None,
    ) -> Pose:
        """A pose from the INS position (NED, m), attitude and gimbal angles (deg).

        The camera centre is ``p_ned + R_nb · lever_arm_body`` (DESIGN.md "Conventions").
        """
        p = np.asarray(position_ned, dtype=float)
        if lever_arm_body is not None and np.any(np.asarray(lever_arm_body) != 0):
            p = p + body_to_ned(roll, pitch, yaw) @ np.asarray(lever_arm_body, dtype=float)
        r = camera_to_ned(roll, pitch, yaw, pan, tilt, gimbal_roll)
        return cls(R_nc=r, C=p)

    @classmethod
    def from_meta(
        cls, meta: Mapping[str, float], origin: GeoOrigin, lever_arm_body: np.ndarray | None = None
    ) -> Pose:
        """A pose from one meta.csv row (geodetic position, attitude and gimbal in degrees)."""
        ned = geodetic_to_ned(float(meta["lat"]), float(meta["lon"]), float(meta["alt"]), origin)
        return cls.from_attitude(
            ned,
            float(meta["roll"]),
            float(meta["pitch"]),
            float(meta["yaw"]),
            float(meta.get("pan", 0.0)),
            float(meta.get("tilt", 0.0)),
            float(meta.get("gimbal_roll", 0.0)),
            lever_arm_body,
        )

    @property
    def R_cn(self) -> np.ndarray:
        """NED -> camera rotation (the transpose of ``R_nc``)."""
        return self.R_nc.T

    @property
    def t(self) -> np.ndarray:
        """OpenCV's translation: ``x_c = R_cn X + t`` with ``t = -R_cn C``."""
        return -self.R_cn @ self.C

    @property
    def optical_axis(self) -> np.ndarray:
        """The camera's viewing direction in NED (unit vector)."""
        return self.R_nc[:, 2].copy()

    def projection_matrix(self, camera: Camera) -> np.ndarray:
        """The 3x4 matrix ``K [R_cn | t]`` of the undistorted pinhole."""
        return camera.K @ np.hstack([self.R_cn, self.t[:, None]])

    def to_camera(self, points_ned: np.ndarray) -> np.ndarray:
        """NED points (..., 3) into the camera frame (..., 3): ``R_ncᵀ (X − C)``."""
        x = np.asarray(points_ned, dtype=float)
        return (x - self.C) @ self.R_nc

    def project(self, camera: Camera, points_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project NED points (..., 3) to pixels (..., 2), distorted; also the in-front mask."""
        return camera.project(self.to_camera(points_ned))

    def rays_ned(self, camera: Camera, pixels: np.ndarray) -> np.ndarray:
        """Unit viewing rays (N, 3) in NED through pixels (N, 2)."""
        return camera.pixel_rays(pixels) @ self.R_nc.T
