"""A known clock offset (clip.yaml nav_accuracy.time_offset_s) moves each pose back along the
motion: hand-worked values on a straight, turning flight."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.formats.clip_types import NavAccuracy
from skysense.geometry.camera import Camera
from skysense.geometry.frames import camera_to_ned
from skysense.geometry.pose import Pose
from skysense.inference.config import load_pipeline_config
from skysense.inference.pipeline import Pipeline


def _pipe(offset_s: float) -> Pipeline:
    cam = Camera.from_fov(160, 120, 60, 45)
    nav = NavAccuracy(1.0, 0.05, offset_s)
    return Pipeline(load_pipeline_config("default"), None, cam, nav_accuracy=nav)


def test_offset_moves_the_pose_back_along_velocity_and_turn() -> None:
    # rows 0.1 s apart: 100 m/s north and a yaw rate of 10 deg/s; the stated offset 0.05 s
    # means each row's pose is 0.05 s ahead of its image: 5 m north and 0.5 deg of yaw
    pipe = _pipe(0.05)
    p0 = Pose(camera_to_ned(0.0, 0.0, 20.0), np.array([0.0, 0.0, -1000.0]))
    p1 = Pose(camera_to_ned(0.0, 0.0, 21.0), np.array([10.0, 0.0, -1000.0]))
    assert pipe.flight.clock_corrected(p0, 0.0) is p0  # nothing to difference against yet
    out = pipe.flight.clock_corrected(p1, 0.1)
    np.testing.assert_allclose(out.C, [5.0, 0.0, -1000.0], atol=1e-9)
    np.testing.assert_allclose(out.R_nc, camera_to_ned(0.0, 0.0, 20.5), atol=1e-9)


def test_no_stated_offset_leaves_the_pose_alone() -> None:
    pipe = _pipe(0.0)
    p0 = Pose(camera_to_ned(0.0, 0.0, 0.0), np.zeros(3))
    p1 = Pose(camera_to_ned(0.0, 0.0, 5.0), np.array([10.0, 0.0, 0.0]))
    pipe.flight.clock_corrected(p0, 0.0)
    assert pipe.flight.clock_corrected(p1, 0.1) is p1


@pytest.mark.parametrize("offset_s", [-0.02, 0.2])
def test_the_correction_is_linear_in_the_offset(offset_s: float) -> None:
    pipe = _pipe(offset_s)
    pipe.flight.clock_corrected(Pose(np.eye(3), np.zeros(3)), 1.0)
    east = Pose(np.eye(3), np.array([0.0, 12.0, 0.0]))  # 24 m/s east
    out = pipe.flight.clock_corrected(east, 1.5)
    np.testing.assert_allclose(out.C, [0.0, 12.0 - 24.0 * offset_s, 0.0], atol=1e-9)
