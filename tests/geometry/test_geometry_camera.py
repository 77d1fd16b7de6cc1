"""The camera model against OpenCV: projection, undistortion, rays and field of view."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.geometry import Camera, Pose

DIST = (-0.21, 0.07, 0.001, -0.0008, -0.01)


@pytest.mark.parametrize("dist", [(0.0,) * 5, DIST], ids=["pinhole", "distorted"])
def test_projection_agrees_with_cv2_projectpoints(dist: tuple[float, ...]) -> None:
    rng = np.random.default_rng(1)
    cam = Camera(800, 600, 692.8, 724.3, 401.5, 298.2, dist)
    pose = Pose.from_attitude(
        rng.normal(size=3) * 100, 3.0, -2.0, 40.0, pan=5.0, tilt=4.0, gimbal_roll=1.0
    )
    # points in a cone in front of the camera, 200 m to 15 km away
    dirs = cam.pixel_rays(rng.uniform([0, 0], [800, 600], size=(200, 2))) if not any(dist) else None
    if dirs is None:
        dirs = np.column_stack(
            [rng.uniform(-0.5, 0.5, 200), rng.uniform(-0.4, 0.4, 200), np.ones(200)]
        )
    pts_cam = dirs * rng.uniform(200, 15000, size=(200, 1))
    pts_ned = pts_cam @ pose.R_nc.T + pose.C
    ours, front = pose.project(cam, pts_ned)
    rvec, _ = cv2.Rodrigues(pose.R_cn)
    ref, _ = cv2.projectPoints(pts_ned.reshape(-1, 1, 3), rvec, pose.t, cam.K, cam.dist_array)
    assert front.all()
    np.testing.assert_allclose(ours, ref.reshape(-1, 2), atol=1e-6)


def test_undistort_then_project_round_trip() -> None:
    cam = Camera(800, 600, 692.8, 724.3, 400.0, 300.0, DIST)
    rng = np.random.default_rng(2)
    px = rng.uniform([50, 50], [750, 550], size=(100, 2))
    rays = cam.pixel_rays(px)
    back, front = cam.project(rays * 1000.0)
    assert front.all()
    np.testing.assert_allclose(back, px, atol=1e-3)


def test_field_of_view_and_from_fov() -> None:
    cam = Camera.from_fov(800, 600, 60.0, 45.0)
    h, v = cam.fov_deg
    assert h == pytest.approx(60.0) and v == pytest.approx(45.0)
    assert cam.fx == pytest.approx(692.82, abs=0.01)
    with pytest.raises(ConfigError, match="hfov"):
        Camera.from_fov(800, 600, 180.0)
    with pytest.raises(ConfigError, match="fx"):
        Camera(800, 600, -1.0, 1.0, 400, 300)


def test_pixel_grid_rays_unit_and_centre_on_axis() -> None:
    cam = Camera.from_fov(64, 48, 60.0)
    rays = cam.pixel_grid_rays()
    assert rays.shape == (48, 64, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=1e-12)
    cam2 = Camera(65, 49, 50.0, 50.0, 32.0, 24.0)
    np.testing.assert_allclose(cam2.pixel_grid_rays()[24, 32], [0, 0, 1], atol=1e-12)
