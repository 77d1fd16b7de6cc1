"""DESIGN.md's frame conventions, held down: signs of pitch, yaw, pan, tilt; camera axes."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.geometry import Camera, Pose, body_to_ned, camera_to_ned, line_of_sight_angles


def _axis(**angles: float) -> np.ndarray:
    keys = dict(
        roll_deg=0.0, pitch_deg=0.0, yaw_deg=0.0, pan_deg=0.0, tilt_deg=0.0, gimbal_roll_deg=0.0
    )
    keys.update(angles)
    return camera_to_ned(**keys)[:, 2]


def test_zero_angles_look_north_with_image_right_east_and_down_down() -> None:
    r = camera_to_ned(0, 0, 0)
    np.testing.assert_allclose(r[:, 2], [1, 0, 0], atol=1e-12)  # optical axis north
    np.testing.assert_allclose(r[:, 0], [0, 1, 0], atol=1e-12)  # image x -> east
    np.testing.assert_allclose(r[:, 1], [0, 0, 1], atol=1e-12)  # image y -> down


@pytest.mark.parametrize("angle", ["pitch_deg", "tilt_deg"])
def test_pitch_and_tilt_up_raise_line_of_sight(angle: str) -> None:
    axis = _axis(**{angle: 10.0})
    assert axis[2] < 0  # NED z is down: negative means up
    _, elev = line_of_sight_angles(
        camera_to_ned(**{"roll_deg": 0, "pitch_deg": 0, "yaw_deg": 0, angle: 10.0})
    )
    assert elev == pytest.approx(10.0)


@pytest.mark.parametrize("angle", ["yaw_deg", "pan_deg"])
def test_positive_yaw_and_pan_look_right(angle: str) -> None:
    axis = _axis(**{angle: 30.0})
    assert axis[1] > 0  # east of north: to the right of a north-flying aircraft
    az, _ = line_of_sight_angles(
        camera_to_ned(**{"roll_deg": 0, "pitch_deg": 0, "yaw_deg": 0, angle: 30.0})
    )
    assert az == pytest.approx(30.0)


def test_positive_roll_lowers_right_wing() -> None:
    right_wing = body_to_ned(20.0, 0.0, 0.0) @ np.array([0.0, 1.0, 0.0])
    assert right_wing[2] > 0  # right wing goes down


def test_rotations_are_proper_and_orthonormal() -> None:
    rng = np.random.default_rng(0)
    for a in rng.uniform(-180, 180, size=(20, 6)):
        r = camera_to_ned(*a)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)


def test_lever_arm_rotates_with_the_body() -> None:
    pose = Pose.from_attitude(np.zeros(3), 0.0, 0.0, 90.0, lever_arm_body=np.array([2.0, 0.0, 0.0]))
    np.testing.assert_allclose(pose.C, [0.0, 2.0, 0.0], atol=1e-12)  # nose points east


def test_point_ahead_projects_to_centre_and_right_point_to_the_right() -> None:
    cam = Camera.from_fov(800, 600, 60.0, 45.0)
    pose = Pose.from_attitude(np.zeros(3), 0.0, 0.0, 0.0)
    uv, front = pose.project(
        cam, np.array([[1000.0, 0.0, 0.0], [1000.0, 100.0, 0.0], [1000.0, 0, -100.0]])
    )
    assert front.all()
    np.testing.assert_allclose(uv[0], [400.0, 300.0], atol=1e-9)
    assert uv[1, 0] > 400.0  # east is right in the image
    assert uv[2, 1] < 300.0  # up is towards the top of the image
    _, front_behind = pose.project(cam, np.array([[-1000.0, 0.0, 0.0]]))
    assert not front_behind.any()
