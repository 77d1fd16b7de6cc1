"""The frame picture of the report: the mask outline, track paths, features and new points land
where they belong in the image."""

from __future__ import annotations

import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.frame_view import (
    FEATURE_BGR,
    MASK_BGR,
    POINT_BGR,
    TRACK_BGR,
    draw_frame_view,
)
from skysense.inference.tracks import Track


def _close(px: np.ndarray, bgr: tuple[int, int, int], tol: int = 40) -> bool:
    return bool(np.all(np.abs(px.astype(int) - np.array(bgr)) <= tol))


def test_mask_tracks_features_and_points_are_drawn_in_place() -> None:
    cam = Camera.from_fov(200, 150, 60.0)
    pose = Pose.from_attitude(np.zeros(3), 0.0, 0.0, 0.0)  # looking north, level
    image = np.full((150, 200), 60, np.uint8)
    mask = np.zeros((150, 200), bool)
    mask[40:100, 100:180] = True
    track = Track.start(0, 0, pose, 0.0, np.array([[20.0, 20.0]]))
    track.add_view(1, pose, 1.0, np.array([[20.0, 60.0]]))
    # a point 5 km ahead and 500 m right projects right of the image centre, on the horizon
    point = np.array([[5000.0, 500.0, 0.0]])
    px, _ = pose.project(cam, point)
    u, v = px[0]
    view = draw_frame_view(image, mask, [track], point, pose, cam, caption="")
    assert view.shape == (150, 200, 3)
    assert _close(view[40, 140], MASK_BGR)  # the mask's top edge is outlined
    assert _close(view[10, 10], (60, 60, 60), tol=1)  # far from everything: untouched
    inside = view[70, 140].astype(int)  # tinted, not outlined
    assert inside[0] > 60 + 20 and not _close(view[70, 140], MASK_BGR, tol=20)
    assert _close(view[40, 20], TRACK_BGR)  # the path from (20, 20) to (20, 60)
    assert _close(view[60, 20], FEATURE_BGR)  # the feature where it is now
    ui, vi = round(float(u)), round(float(v))
    assert _close(view[vi, ui], POINT_BGR, tol=60)


def test_large_frames_are_shrunk_and_gray_frames_become_colour() -> None:
    cam = Camera.from_fov(1600, 1200, 60.0)
    pose = Pose.from_attitude(np.zeros(3), 0.0, 0.0, 0.0)
    view = draw_frame_view(np.zeros((1200, 1600), np.uint8), None, [], np.zeros((0, 3)), pose,
                           cam, caption="frame 7")
    assert view.shape == (720, 960, 3)
    assert view[5:30, 5:100].max() > 200  # the caption is written (anti-aliased white)


def test_a_rerun_replaces_the_earlier_runs_pictures(tmp_path, tiny_clip) -> None:
    """A run folder is replaced whole, so a shorter run never inherits a longer run's pictures."""
    from skysense.cli import main

    clip = tiny_clip(tmp_path / "clip")
    out = tmp_path / "run"
    args = ["run", "--clip", str(clip), "--mask-source", "truth", "--baseline-m", "10",
            "--out", str(out), "--no-report"]
    assert main(args) == 0
    (out / "views").mkdir(exist_ok=True)
    (out / "views" / "03_3.8_km.jpg").write_bytes(b"from a longer run")
    assert main(args) == 0
    assert not (out / "views" / "03_3.8_km.jpg").exists()
