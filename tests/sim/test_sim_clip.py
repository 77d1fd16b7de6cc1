"""Clips: complete, readable, masks where clouds are, truth boxes that enclose the masks."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.core.errors import DataError
from skysense.formats import read_clip
from skysense.geometry import Pose
from skysense.sim import load_scenario, render_clip


def _hull_mask(pose: Pose, clip, truth, shape, shift=np.zeros(3)) -> np.ndarray:
    out = np.zeros(shape, np.uint8)
    for c in truth:
        uv, front = pose.project(clip.info.camera, c.corners() + shift)
        assert front.all()
        hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2)
        cv2.fillConvexPoly(
            out, np.round(hull * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4
        )
    return cv2.dilate(out, np.ones((3, 3), np.uint8)).astype(bool)


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory, small_paper) -> Path:
    out = tmp_path_factory.mktemp("clips") / "paper250"
    s = load_scenario("paper-approach", speed_kt=250, size=[160, 120], max_frames=8, fps=0.25)
    summary = render_clip(s, out, workers=1)
    assert summary.frames == 8
    return out


def test_clip_is_complete_and_readable(clip_dir: Path):
    clip = read_clip(clip_dir)
    assert len(clip) == 8 and clip.has_masks
    assert clip.info.fps == 0.25
    assert clip.info.camera.width == 160 and clip.info.camera.height == 120
    assert [c.name for c in clip.truth] == ["large", "small"]
    for row in clip.rows():
        f = row["frame"]
        img = cv2.imread(str(clip.frame_path(f)), cv2.IMREAD_UNCHANGED)
        mask = cv2.imread(str(clip.mask_path(f)), cv2.IMREAD_UNCHANGED)
        assert img.shape == (120, 160, 3) and mask.shape == (120, 160)
        assert set(np.unique(mask)) <= {0, 255}
    assert not list(clip_dir.parent.glob(".*tmp*"))  # nothing left aside


def test_masks_nonempty_and_inside_projected_truth(clip_dir: Path):
    clip = read_clip(clip_dir)
    for row in clip.rows():
        pose = Pose.from_meta(row, clip.info.origin, np.asarray(clip.info.lever_arm_body))
        mask = cv2.imread(str(clip.mask_path(row["frame"])), cv2.IMREAD_GRAYSCALE) > 0
        assert mask.sum() > 20, f"frame {row['frame']} has clouds in view but an empty mask"
        hull = _hull_mask(pose, clip, clip.truth, mask.shape)
        assert not np.any(mask & ~hull), f"frame {row['frame']}: mask outside the truth boxes"
        # and the boxes are tight: most of the hull area is cloud
        assert mask.sum() > 0.3 * hull.sum()


def test_meta_poses_reproduce_the_rendering_pose(small_paper):
    clip_rows = __import__("skysense.sim", fromlist=["meta_rows"]).meta_rows(
        small_paper, np.array([0.0, 3.0])
    )
    from skysense.geometry import GeoOrigin

    o = small_paper.origin
    for row, t in zip(clip_rows, (0.0, 3.0), strict=True):
        pose = Pose.from_meta(row, GeoOrigin(o.lat, o.lon, o.alt))
        true = small_paper.pose(t)
        assert np.allclose(pose.C, true.C, atol=1e-3) and np.allclose(
            pose.R_nc, true.R_nc, atol=1e-9
        )


def test_ins_noise_and_time_offset_change_only_the_metadata(small_paper):
    from skysense.sim import meta_rows

    times = np.arange(200) / 10.0
    clean = meta_rows(small_paper, times)
    noisy_s = load_scenario(
        "paper-approach", speed_kt=250, ins_noise={"position_m": 5.0, "attitude_deg": 0.5}
    )
    noisy = meta_rows(noisy_s, times)
    yaw = np.array([r["yaw"] for r in noisy])
    yaw = (yaw + 180) % 360 - 180
    assert 0.35 < yaw.std() < 0.65
    dlat = np.array([r["lat"] - c["lat"] for r, c in zip(noisy, clean, strict=True)]) * 111_000
    assert 3.0 < dlat.std() < 7.0
    late = meta_rows(load_scenario("paper-approach", speed_kt=250, time_offset_s=0.2), times)
    dn = (late[50]["lat"] - clean[50]["lat"]) * 111_200
    assert dn == pytest.approx(0.2 * small_paper.speed_ms, rel=0.01)
    assert [r["t"] for r in late] == [r["t"] for r in clean]


def test_wind_moves_clouds_and_truth_moves_with_it(tmp_path: Path):
    wind = [0.0, 15.0, 0.0]
    s = load_scenario(
        "paper-approach", speed_kt=250, size=[160, 120], max_frames=3, fps=0.05, wind_ned_ms=wind
    )
    render_clip(s, tmp_path / "windy", workers=1)
    clip = read_clip(tmp_path / "windy")
    assert clip.info.extra["wind_ned"] == wind
    last = clip.meta[-1]
    pose = Pose.from_meta(last, clip.info.origin)
    mask = cv2.imread(str(clip.mask_path(last["frame"])), cv2.IMREAD_GRAYSCALE) > 0
    shift = np.asarray(wind) * last["t"]
    assert not np.any(mask & ~_hull_mask(pose, clip, clip.truth, mask.shape, shift))
    assert np.any(mask & ~_hull_mask(pose, clip, clip.truth, mask.shape))  # it did move


def test_refuses_to_overwrite_a_foreign_folder(tmp_path: Path, small_paper):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "notes.txt").write_text("mine")
    with pytest.raises(DataError, match="is not a skysense clip"):
        render_clip(small_paper, tmp_path / "x", workers=1)
    assert (tmp_path / "x" / "notes.txt").read_text() == "mine"


def test_cli_clip_and_bad_input(tmp_path: Path, capsys):
    out = tmp_path / "c"
    rc = main(
        [
            "sim",
            "clip",
            "--scenario",
            "paper-approach",
            "--speed-kt",
            "250",
            "--size",
            "64x48",
            "--max-frames",
            "2",
            "--out",
            str(out),
            "--workers",
            "1",
        ]
    )
    assert rc == 0 and len(read_clip(out)) == 2
    assert main(["sim", "clip", "--speed-kt", "-1", "--out", str(tmp_path / "d")]) == 2  # usage
    err = capsys.readouterr().err
    assert "--speed-kt must be a finite number > 0" in err and "Traceback" not in err
    assert not (tmp_path / "d").exists()
    assert main(["sim", "clip", "--size", "banana", "--out", str(tmp_path / "d")]) == 2


def test_clip_runs_until_the_clouds_leave_the_view(tmp_path: Path):
    s = load_scenario("paper-approach", speed_kt=250, size=[96, 72], fps=0.1)
    summary = render_clip(s, tmp_path / "full", workers=1)
    assert 8 <= summary.frames <= 12 and all(c > 0 for c in summary.cloud_pixels)
    from skysense.sim import render, scenario_world

    t_next = summary.duration_s + 10.0
    assert not render(scenario_world(s), s.camera(), s.pose(t_next), t_next).mask.any()
    assert len(list((tmp_path / "full" / "frames").iterdir())) == summary.frames


def test_lens_distortion_matches_opencv():
    from skysense.sim import render, scenario_world

    dist = [-0.12, 0.03, 0.0, 0.0, 0.0]
    s0 = load_scenario("paper-approach", speed_kt=250, size=[320, 240])
    s1 = load_scenario("paper-approach", speed_kt=250, size=[320, 240], distortion=dist)
    cam = s1.camera()
    assert cam.dist[:2] == (-0.12, 0.03)
    m0 = render(scenario_world(s0), s0.camera(), s0.pose(90.0), 90.0).mask
    m1 = render(scenario_world(s1), cam, s1.pose(90.0), 90.0).mask
    und = cv2.undistort(m1.astype(np.uint8) * 255, cam.K, cam.dist_array) > 127
    iou = (und & m0).sum() / (und | m0).sum()
    raw = (m1 & m0).sum() / (m1 | m0).sum()
    assert iou > 0.95 and raw < iou - 0.02
