"""Clip I/O: a written clip reads back; malformed headers, metadata and truth are named errors."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from skysense.core.errors import DataError
from skysense.formats import (
    ClipInfo,
    TruthCloud,
    meta_csv_text,
    read_clip,
    write_clip_header,
    write_text_atomic,
)
from skysense.geometry import Camera, GeoOrigin

ROW = {
    "frame": 0,
    "t": 0.0,
    "lat": 47.95,
    "lon": 11.6,
    "alt": 1500.0,
    "roll": 0.0,
    "pitch": 0.0,
    "yaw": 0.0,
    "pan": 0.0,
    "tilt": 0.0,
    "gimbal_roll": 0.0,
}


def _make_clip(root: Path, n: int = 3, truth: bool = True) -> None:
    info = ClipInfo(
        fps=10.0, camera=Camera.from_fov(80, 60, 60.0, 45.0), origin=GeoOrigin(47.95, 11.6, 1500.0)
    )
    clouds = [TruthCloud("c1", (15000.0, 0.0, 0.0), (4000.0, 4000.0, 1000.0))] if truth else None
    write_clip_header(root, info, clouds)
    rows = [dict(ROW, frame=i, t=0.1 * i, extra_col=7.0) for i in range(n)]
    write_text_atomic(root / "meta.csv", meta_csv_text(rows, extra_columns=("extra_col",)))
    (root / "frames").mkdir(exist_ok=True)
    for i in range(n):  # the reader checks every frame's header
        cv2.imwrite(str(root / "frames" / f"{i:06d}.png"), np.zeros((60, 80), np.uint8))


def test_round_trip(tmp_path: Path) -> None:
    _make_clip(tmp_path)
    clip = read_clip(tmp_path)
    assert len(clip) == 3 and clip.info.fps == 10.0
    assert clip.info.camera.width == 80
    assert clip.meta[2]["t"] == pytest.approx(0.2) and clip.meta[2]["frame"] == 2
    assert clip.meta[0]["extra_col"] == 7.0  # extra columns kept, ignored by consumers
    c = clip.truth[0]
    np.testing.assert_allclose(c.lo, [13000, -2000, -500])
    assert c.corners().shape == (8, 3)
    assert clip.frame_path(0).name == "000000.png" and clip.read_frame(0).shape == (60, 80)


def test_clip_without_truth_and_with_jpg_frames(tmp_path: Path) -> None:
    _make_clip(tmp_path, truth=False)
    (tmp_path / "frames" / "000001.png").unlink()
    cv2.imwrite(str(tmp_path / "frames" / "000001.jpg"), np.zeros((60, 80, 3), np.uint8))
    clip = read_clip(tmp_path)
    assert clip.truth is None
    assert clip.frame_path(1).name == "000001.jpg"


def _edit_yaml(path: Path, **changes: object) -> None:
    data = yaml.safe_load(path.read_text())
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    path.write_text(yaml.safe_dump(data))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"camera": None}, "camera intrinsics missing"),
        (
            {"camera": {"width": 80, "height": 60, "fx": "a", "fy": 1, "cx": 1, "cy": 1}},
            "camera.fx",
        ),
        ({"fps": -1}, "fps"),
        ({"format": "other/2"}, "format"),
        ({"origin": {"lat": 1}}, "origin"),
    ],
    ids=["no-camera", "bad-fx", "fps", "format", "origin"],
)
def test_bad_clip_yaml_is_named(tmp_path: Path, change: dict, message: str) -> None:
    _make_clip(tmp_path)
    _edit_yaml(tmp_path / "clip.yaml", **change)
    with pytest.raises(DataError, match=message) as exc:
        read_clip(tmp_path)
    assert "clip.yaml" in str(exc.value)


def test_backward_time_and_missing_column(tmp_path: Path) -> None:
    _make_clip(tmp_path)
    rows = [dict(ROW, frame=0, t=1.0), dict(ROW, frame=1, t=0.5)]
    (tmp_path / "meta.csv").write_text(meta_csv_text(rows))
    with pytest.raises(DataError, match="does not increase"):
        read_clip(tmp_path)
    (tmp_path / "meta.csv").write_text("frame,t,lat\n0,0,1\n")
    with pytest.raises(DataError, match="missing columns"):
        read_clip(tmp_path)


def test_nan_rows_are_kept_for_the_pipeline_to_skip(tmp_path: Path) -> None:
    _make_clip(tmp_path)
    text = (tmp_path / "meta.csv").read_text().splitlines()
    cells = text[2].split(",")
    cells[3] = ""  # lon of frame 1 missing
    text[2] = ",".join(cells)
    (tmp_path / "meta.csv").write_text("\n".join(text) + "\n")
    clip = read_clip(tmp_path)
    assert math.isnan(clip.meta[1]["lon"])


def test_bad_truth(tmp_path: Path) -> None:
    _make_clip(tmp_path)
    (tmp_path / "truth.yaml").write_text(
        "clouds: [{name: a, center_ned: [0, 0, 0], size_ned: [1, -1, 1]}]\n"
    )
    with pytest.raises(DataError, match="positive"):
        read_clip(tmp_path)


def test_files_moved_into_place_are_as_readable_as_plain_ones(tmp_path) -> None:
    import os

    from skysense.formats.clip import write_text_atomic
    from skysense.formats.run import write_npz_atomic

    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "report.html", "<html></html>")
        write_npz_atomic(tmp_path / "grid.npz", {"a": [1, 2]})
    finally:
        os.umask(old)
    for name in ("report.html", "grid.npz"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.npz", "report.html"]
