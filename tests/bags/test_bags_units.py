"""The bag modules one by one: interpolation, conventions, messages, samples.npz, the CLI's
usage errors. Golden values are worked out by hand in each docstring."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from skysense.bags.conventions import Conventions, euler_zyx_deg, quaternions
from skysense.bags.interp import Series, coverage, interp_linear, interp_slerp, sorted_series
from skysense.cli import main
from skysense.geometry.frames import body_to_ned, gimbal_to_body

NS = 1_000_000_000


def test_slerp_halfway_and_exact_at_samples() -> None:
    """Yaw 10° then 50° (about NED down): halfway in time is 30°, a quarter 20°."""
    q = quaternions(np.stack([body_to_ned(0, 0, 10), body_to_ned(0, 0, 50)]))
    s = Series("/imu", np.array([0, 2 * NS], np.int64), q)
    r = interp_slerp(s, np.array([0, NS // 2, NS, 2 * NS], np.int64))
    _, _, yaw = euler_zyx_deg(r)
    assert yaw == pytest.approx([10.0, 20.0, 30.0, 50.0], abs=1e-12)


def test_linear_unwraps_angles_and_is_exact_at_samples() -> None:
    """Longitude 179.9° then -179.9° is 0.2° east, not 359.8° west: halfway is ±180°."""
    s = Series("/fix", np.array([0, NS], np.int64), np.array([[179.9], [-179.9]]))
    out = interp_linear(s, np.array([0, NS // 2, NS], np.int64), period=360.0)[:, 0]
    assert out[0] == 179.9 and out[2] == -179.9
    assert abs((out[1] + 180) % 360 - 180) == pytest.approx(180.0)
    lat = Series("/fix", np.array([0, 3], np.int64), np.array([[0.1], [0.7]]))
    assert interp_linear(lat, np.array([1], np.int64))[0, 0] == pytest.approx(0.3)


def test_coverage_finds_gaps_and_ends() -> None:
    s = Series("/fix", np.array([0, 1, 2, 5, 6]) * NS, np.zeros((5, 1)))
    t = np.array([-1, 0, 1.5, 3, 4, 5.5, 7]) * NS
    before, after, gaps = coverage(s, t.astype(np.int64), max_gap_ns=2 * NS)
    assert before.tolist() == [True, False, False, False, False, False, False]
    assert after.tolist() == [False] * 6 + [True]
    assert len(gaps) == 1 and (gaps[0].start_ns, gaps[0].end_ns) == (2 * NS, 5 * NS)
    assert gaps[0].frames.tolist() == [3, 4]


def test_sorted_series_reports_backwards_and_merges_repeats() -> None:
    s, back = sorted_series("/fix", [0, 10, 10, 5, 20], [[0], [1], [2], [3], [4]])
    assert s.stamps.tolist() == [0, 10, 20] and s.values[:, 0].tolist() == [0, 2, 4]
    assert back == [(3, 5, 10)]


@pytest.mark.parametrize(
    "conv",
    [
        Conventions(),
        Conventions("enu", "flu"),
        Conventions("enu", "frd"),
        Conventions("ned", "flu"),
    ],
    ids=lambda c: c.label(),
)
def test_conventions_are_inverse(conv: Conventions) -> None:
    r = body_to_ned(12.0, -34.0, 156.0)
    np.testing.assert_allclose(conv.r_nb(conv.r_wb(r)), r, atol=1e-15)
    np.testing.assert_allclose(conv.to_ned(conv.from_ned(np.array([1.0, 2, 3]))), [1, 2, 3])


def test_enu_flu_golden() -> None:
    """ENU/FLU identity = body x along east, y north, z up: NED yaw 90°, level. A FLU gimbal
    at pan 20°, tilt 5°, roll 0.1 rad is the rotation R = Rz Ry Rx in FLU axes; in FRD axes
    that is B R B (B = diag(1, -1, -1)), which the converted angles must give."""
    roll, pitch, yaw = euler_zyx_deg(Conventions("enu", "flu").r_nb(np.eye(3))[None])
    assert (roll[0], pitch[0], yaw[0]) == pytest.approx((0.0, 0.0, 90.0))
    a = (math.radians(20), math.radians(5), 0.1)
    b = np.diag([1.0, -1, -1])
    r_flu = gimbal_to_body(*np.degrees(a))  # the same formula, read in FLU axes
    pan, tilt, groll = Conventions("enu", "flu").gimbal(*a)
    np.testing.assert_allclose(
        gimbal_to_body(*np.degrees([pan, tilt, groll])), b @ r_flu @ b, atol=1e-15
    )
    assert (math.degrees(pan), math.degrees(tilt)) == pytest.approx((-20.0, -5.0))


def test_occupancy_grid_layout() -> None:
    """Cells (n=2, e=-1) p=0.8 and (n=3, e=1) p=0.25 with the aircraft in cell (0, 0), 300 m:
    window n 0..3 (4 rows), e -1..1 (3 columns); origin x = -300 (east), y = 0 (north);
    row 2 column 0 holds 80, row 3 column 2 holds 25."""
    from skysense.bags.gridmsgs import occupancy_grid_msg

    msg = occupancy_grid_msg(
        5,
        np.array([[2, -1], [3, 1]]),
        np.array([0.8, 0.25]),
        300.0,
        np.array([10.0, 20.0, -1500.0]),
    )
    assert (msg.info.height, msg.info.width, msg.info.resolution) == (4, 3, 300.0)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-300.0, 0.0)
    grid = msg.data.reshape(4, 3)
    assert grid[2, 0] == 80 and grid[3, 2] == 25 and int(grid.sum()) == 105
    assert msg.header.frame_id == "map"


def test_pointcloud_is_enu_float32() -> None:
    from skysense.bags.gridmsgs import pointcloud_msg

    msg = pointcloud_msg(7, np.array([[1000.0, 20.0, -300.0], [5.0, -6.0, 7.0]]))
    xyz = np.frombuffer(msg.data.tobytes(), "<f4").reshape(-1, 3)
    np.testing.assert_array_equal(xyz, [[20.0, 1000.0, 300.0], [-6.0, 5.0, -7.0]])
    assert (msg.width, msg.height, msg.row_step) == (2, 1, 24)
    assert pointcloud_msg(7, np.zeros((0, 3))).width == 0


def test_samples_npz_round_trip(tmp_path: Path) -> None:
    from skysense.formats.samples import read_samples_npz, write_samples_npz

    recs = [
        {
            "frame": 3,
            "t": 0.5,
            "camera_ned": np.array([1.0, 2, 3]),
            "points": np.ones((2, 3)),
            "keys3d": np.array([[1, 2, 3]]),
            "p3d": np.array([0.7]),
            "keys2d": np.zeros((0, 2)),
            "p2d": np.zeros(0),
        },
        {
            "frame": 9,
            "t": 1.5,
            "camera_ned": np.array([4.0, 5, 6]),
            "points": np.zeros((0, 3)),
            "keys3d": np.array([[1, 2, 3], [4, 5, 6]]),
            "p3d": np.array([0.9, 0.2]),
            "keys2d": np.array([[7, 8]]),
            "p2d": np.array([0.6]),
        },
    ]
    write_samples_npz(
        tmp_path / "s.npz",
        recs,
        origin=(47.0, 11.0, 900.0),
        time_origin_ns=10 * NS,
        cell_m=300.0,
        occupied=0.5,
    )
    run = read_samples_npz(tmp_path / "s.npz")
    assert [s.frame for s in run.samples] == [3, 9] and run.cell_m == 300.0
    assert [run.stamp_ns(s) for s in run.samples] == [10 * NS + NS // 2, 11 * NS + NS // 2]
    assert run.samples[0].points.shape == (2, 3) and run.samples[1].points.shape == (0, 3)
    np.testing.assert_array_equal(run.samples[1].keys3d, [[1, 2, 3], [4, 5, 6]])
    assert run.samples[0].keys2d.shape == (0, 2) and run.samples[1].p2d.tolist() == [0.6]


def test_image_array_strips_row_padding_and_converts_rgb() -> None:
    from skysense.bags.messages import MessageError, image_array, typestore

    t = typestore().types
    hdr = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
    )
    rgb = np.zeros((2, 3, 3), np.uint8)
    rgb[..., 0] = 200  # red
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    msg = t["sensor_msgs/msg/Image"](
        header=hdr,
        height=2,
        width=3,
        encoding="rgb8",
        is_bigendian=0,
        step=12,
        data=padded.reshape(-1),
    )
    bgr = image_array(msg)
    assert bgr.shape == (2, 3, 3) and (bgr[..., 2] == 200).all() and (bgr[..., 0] == 0).all()
    bad = t["sensor_msgs/msg/Image"](
        header=hdr,
        height=2,
        width=3,
        encoding="mono16",
        is_bigendian=0,
        step=6,
        data=np.zeros(12, np.uint8),
    )
    with pytest.raises(MessageError, match="mono16"):
        image_array(bad)


def test_camera_from_ros_calibration_file(tmp_path: Path) -> None:
    from skysense.bags.camera import camera_from_yaml
    from skysense.core.errors import DataError

    p = tmp_path / "cam.yaml"
    p.write_text(
        "image_width: 640\nimage_height: 480\ncamera_name: cam\n"
        "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 510, 240, 0, 0, 1]}\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.2, 0, 0, 0.03]}\n"
    )
    cam = camera_from_yaml(p)
    assert (cam.width, cam.fx, cam.fy, cam.cx, cam.cy) == (640, 500, 510, 320, 240)
    assert cam.dist == (0.1, -0.2, 0.0, 0.0, 0.03)
    p.write_text(p.read_text().replace("plumb_bob", "equidistant"))
    with pytest.raises(DataError, match="equidistant"):
        camera_from_yaml(p)


def test_cli_usage_and_input_errors(tmp_path: Path, capsys) -> None:
    assert main(["data", "import-bag", str(tmp_path / "nope"), "--out", str(tmp_path / "c")]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"error: {tmp_path / 'nope'}: bag not found"
    assert main(["data", "import-bag", "x", "--out", "y", "--every", "0"]) == 2
    assert main(["data", "import-bag", "x", "--out", "y", "--origin", "1,2"]) == 2
    assert main(["data", "import-bag", "x", "--out", "y", "--every", "2", "--fps", "3"]) == 2
    assert "exclude each other" in capsys.readouterr().err
    assert (
        main(
            [
                "run",
                "--clip",
                "c",
                "--mask-source",
                "truth",
                "--out",
                "r",
                "--bag-out",
                str(tmp_path / "r.bag"),
            ]
        )
        == 2
    )
    assert "ROS 1" in capsys.readouterr().err
    (tmp_path / "notabag").mkdir()
    (tmp_path / "notabag" / "x").write_text("")
    assert main(["report", str(tmp_path), "--bag", str(tmp_path / "notabag")]) == 2
