"""The pinhole camera with OpenCV's distortion model (k1, k2, p1, p2, k3)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import cv2
import numpy as np

from skysense.core.checks import Gt, Interval, check_range, check_shape, checked
from skysense.core.errors import ConfigError

#: an image side, px
_Side = Annotated[int, Interval(ge=1, le=100_000)]


@dataclass(frozen=True)
@checked("camera")
class Camera:
    """Intrinsics of one camera in pixels, with OpenCV distortion ``[k1, k2, p1, p2, k3]``."""

    width: _Side
    height: _Side
    fx: Annotated[float, Gt(0)]
    fy: Annotated[float, Gt(0)]
    cx: float
    cy: float
    dist: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        d = tuple(float(v) for v in self.dist)
        if len(d) not in (4, 5, 8):
            raise ConfigError(f"camera.dist must have 4, 5 or 8 coefficients, got {len(d)}")
        object.__setattr__(self, "dist", d + (0.0,) * (5 - len(d)) if len(d) == 4 else d)

    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        hfov_deg: float,
        vfov_deg: float | None = None,
        dist: tuple[float, ...] = (0.0,) * 5,
    ) -> Camera:
        """A centred camera with the given horizontal (and vertical) field of view in degrees."""
        check_range(hfov_deg, "hfov_deg", low=0, high=179, low_open=True)
        fx = width / 2.0 / np.tan(np.radians(hfov_deg) / 2.0)
        if vfov_deg is None:
            fy = fx
        else:
            check_range(vfov_deg, "vfov_deg", low=0, high=179, low_open=True)
            fy = height / 2.0 / np.tan(np.radians(vfov_deg) / 2.0)
        return cls(width, height, float(fx), float(fy), width / 2.0, height / 2.0, tuple(dist))

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_array(self) -> np.ndarray:
        """The distortion coefficients as OpenCV wants them."""
        return np.asarray(self.dist, dtype=float)

    @property
    def has_distortion(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return bool(np.any(self.dist_array != 0.0))

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view of the undistorted pinhole, degrees."""
        h = 2.0 * np.degrees(np.arctan(self.width / 2.0 / self.fx))
        v = 2.0 * np.degrees(np.arctan(self.height / 2.0 / self.fy))
        return float(h), float(v)

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project camera-frame points to pixels.

        Written out in numpy (OpenCV's model, as documented for ``cv2.projectPoints``) so that
        any leading shape works and points behind the camera are flagged instead of mirrored;
        a test holds it to ``cv2.projectPoints`` within 1e-6 px.

        Args:
            points_cam: (..., 3) points in the camera frame, metres.

        Returns:
            pixels (..., 2) and a bool mask (...) of points in front of the camera (z > 0).
        """
        p = check_shape(np.asarray(points_cam, dtype=float), ["*", 3], "points_cam")
        z = p[..., 2]
        front = z > 1e-9
        safe_z = np.where(front, z, 1.0)
        x = p[..., 0] / safe_z
        y = p[..., 1] / safe_z
        if self.has_distortion:
            k1, k2, p1, p2, k3 = self.dist[:5]
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            x, y = xd, yd
        uv = np.stack([self.fx * x + self.cx, self.fy * y + self.cy], axis=-1)
        return uv, front

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Remove lens distortion from pixel coordinates (N, 2) -> ideal pinhole pixels (N, 2)."""
        px = check_shape(np.asarray(pixels, dtype=np.float64), ["N", 2], "pixels")
        if not self.has_distortion or len(px) == 0:
            return px.copy()
        out = cv2.undistortPoints(px.reshape(-1, 1, 2), self.K, self.dist_array, P=self.K)
        return out.reshape(-1, 2)

    def pixel_rays(self, pixels: np.ndarray) -> np.ndarray:
        """Unit rays in the camera frame through pixels (N, 2), distortion removed; (N, 3)."""
        und = self.undistort_pixels(pixels)
        x = (und[:, 0] - self.cx) / self.fx
        y = (und[:, 1] - self.cy) / self.fy
        rays = np.stack([x, y, np.ones_like(x)], axis=-1)
        return rays / np.linalg.norm(rays, axis=-1, keepdims=True)

    def pixel_grid_rays(self) -> np.ndarray:
        """Unit rays through every pixel centre, shape (height, width, 3), camera frame."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        rays = self.pixel_rays(np.stack([u.ravel(), v.ravel()], axis=-1))
        return rays.reshape(self.height, self.width, 3)

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether pixel coordinates (..., 2) fall inside the image (with a margin in px)."""
        u, v = pixels[..., 0], pixels[..., 1]
        return (
            (u >= -0.5 - margin)
            & (u < self.width - 0.5 + margin)
            & (v >= -0.5 - margin)
            & (v < self.height - 0.5 + margin)
        )
