"""The frame pictures of the report: drawn by skysense.report from RUN/views.npz, with the mask
outline, track paths, features and new points where they belong in the image."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.tracks import Track
from skysense.report.frame_views import (
    FEATURE_BGR,
    MASK_BGR,
    POINT_BGR,
    TRACK_BGR,
    draw_frame_view,
)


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
    px, _ = pose.project(cam, np.array([[5000.0, 500.0, 0.0]]))
    u, v = px[0]
    view = draw_frame_view(image, mask, [track.obs], px, caption="")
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
    view = draw_frame_view(
        np.zeros((1200, 1600), np.uint8), None, [], np.zeros((0, 2)), caption="frame 7"
    )
    assert view.shape == (720, 960, 3)
    assert view[5:30, 5:100].max() > 200  # the caption is written (anti-aliased white)


def _run(clip: Path, out: Path, *extra: str) -> list[str]:
    return [
        "run",
        "--clip",
        str(clip),
        "--mask-source",
        "truth",
        "--baseline-m",
        "10",
        "--out",
        str(out),
        *extra,
    ]


def test_a_rerun_replaces_the_earlier_runs_pictures(tmp_path, tiny_clip) -> None:
    """A run folder is replaced whole, so a shorter run never inherits a longer run's pictures;
    with --no-report the run keeps views.npz and draws no pictures."""
    from skysense.cli import main

    clip = tiny_clip(tmp_path / "clip")
    out = tmp_path / "run"
    assert main(_run(clip, out, "--no-report")) == 0
    (out / "views").mkdir(exist_ok=True)
    (out / "views" / "03_3.8_km.jpg").write_bytes(b"from a longer run")
    assert main(_run(clip, out, "--no-report")) == 0
    assert (out / "views.npz").is_file() and not (out / "views").exists()


def test_report_later_draws_the_same_pictures_as_the_run(tmp_path, tiny_clip) -> None:
    """``skysense run --no-report`` then ``skysense report RUN`` gives the pictures a run with
    its report draws: the runtime only keeps the data, the report draws from the files."""
    from skysense.cli import main

    clip = tiny_clip(tmp_path / "clip", n=16, size=(160, 120))
    with_report, later = tmp_path / "a", tmp_path / "b"
    assert main(_run(clip, with_report)) == 0
    assert main(_run(clip, later, "--no-report")) == 0
    assert not (later / "views").exists() and not (later / "report.html").exists()
    assert main(["report", str(later)]) == 0
    names = sorted(p.name for p in (with_report / "views").glob("*.jpg"))
    assert names and names == sorted(p.name for p in (later / "views").glob("*.jpg"))
    assert names[-1].endswith("_end.jpg")
    for name in names:
        a = cv2.imread(str(with_report / "views" / name))
        b = cv2.imread(str(later / "views" / name))
        assert a.shape == (120, 160, 3) and np.array_equal(a, b), name
    page = (later / "report.html").read_text()
    assert page.count("data:image/jpeg;base64,") == len(names)


def test_report_on_a_broken_views_file_is_one_clear_error(tmp_path, tiny_clip, capsys) -> None:
    from skysense.cli import main

    out = tmp_path / "run"
    assert main(_run(tiny_clip(tmp_path / "clip"), out, "--no-report")) == 0
    (out / "views.npz").write_bytes(b"PK\x03\x04 not really a zip")
    capsys.readouterr()
    assert main(["report", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a views file" in err
    assert f"{out / 'views.npz'}:" in err  # named in the run, not in its staged copy
    assert not (out / "report.html").exists()  # the run folder is left as it was
