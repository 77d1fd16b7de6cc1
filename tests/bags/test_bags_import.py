"""Bags as a recorder writes them (ROS conventions, own rates, flaws), imported into clips."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from skysense.cli import main
from skysense.formats import read_clip

NS = 1_000_000_000
IMG = np.full((24, 32, 3), 128, np.uint8)


def _q(axis: str, deg: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler(axis, deg, degrees=True).as_quat()


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()


def _ros_flight(
    flight,
    seconds=2.0,
    fps=10,
    nav_hz=50,
    nav_offset_ns=7_000_000,
    t0=1_700_000_000 * NS,
    yaw_rate=10.0,
    skip_nav=(),
    out_of_order=None,
    topics=("fix", "imu", "joints"),
):
    """A REP 103 (ENU/FLU) flight: north at 0.001°/s, yawing left at yaw_rate °/s, gimbal
    panned 20° left and tilted 5° down (FLU joint angles), images and nav at their own rates;
    no fixes within the ``skip_nav`` intervals (s)."""
    stamps = [t0 + round(k * NS / fps) for k in range(int(seconds * fps))]
    if out_of_order is not None:
        i = out_of_order
        stamps[i], stamps[i + 1] = stamps[i + 1], stamps[i]
    for k, ns in enumerate(stamps):
        flight.image(ns, IMG, log_ns=t0 + round(k * NS / fps) + 1000)
    flight.camera_info(t0, 32, 24)
    n_nav = int(seconds * nav_hz) + 2
    for k in range(-1, n_nav):
        ns = t0 + nav_offset_ns + round(k * NS / nav_hz)
        s = (ns - t0) / NS
        if "fix" in topics and not any(a <= s < b for a, b in skip_nav):
            flight.fix(ns, 47.9 + 0.001 * s, 11.6, 1500.0)
        if "imu" in topics:
            # facing north in ENU is +90° about up; yawing left adds about up
            flight.imu(ns, _q("z", 90.0 + yaw_rate * s))
        if "joints" in topics:
            flight.joints(ns, ["roll", "tilt", "pan"], [0.0, math.radians(5.0), math.radians(20.0)])
    return stamps


def test_ros_conventions_and_interpolation(tmp_path: Path, flight) -> None:
    """Golden values by hand: ENU yaw 90° + 10°/s · t (left turn) is NED yaw -10°/s · t; FLU
    pan +20° (left) is pan -20°, FLU tilt +5° (down) is tilt -5°; lat moves 0.001°/s and is
    linear between the 50 Hz samples, 7 ms off the image stamps."""
    stamps = _ros_flight(flight)
    bag = flight.write(tmp_path / "flight")
    out = tmp_path / "clip"
    args = ["--world", "enu", "--body", "flu"]
    assert main(["data", "import-bag", str(bag), "--out", str(out), *args]) == 0
    clip = read_clip(out)
    assert [r["frame"] for r in clip.meta] == list(range(20))
    assert clip.info.extra["time_origin_ns"] == stamps[0]
    assert clip.info.fps == 10.0 and clip.info.camera.fx == 40.0
    for r in clip.meta:
        s = r["t"]
        assert r["lat"] == pytest.approx(47.9 + 0.001 * s, abs=1e-11)
        assert r["yaw"] == pytest.approx(-10.0 * s, abs=1e-8)
        assert r["pitch"] == pytest.approx(0.0, abs=1e-9) and r["roll"] == pytest.approx(
            0, abs=1e-9
        )
        assert r["pan"] == pytest.approx(-20.0) and r["tilt"] == pytest.approx(-5.0)
        assert r["gimbal_roll"] == pytest.approx(0.0)
    assert clip.info.origin.lat == pytest.approx(47.9, abs=1e-11)


def test_nose_up_in_flu_is_positive_pitch(tmp_path: Path, flight) -> None:
    """FLU: rotating about y (left) by -10° lifts the nose; DESIGN.md: pitch +10°."""
    t0 = 5 * NS
    for k in range(3):
        ns = t0 + k * NS // 10
        flight.image(ns, IMG)
        flight.fix(ns, 47.9, 11.6, 1500.0)
        flight.imu(ns, _qmul(_q("z", 90.0), _q("y", -10.0)))
    flight.camera_info(t0, 32, 24)
    bag = flight.write(tmp_path / "b")
    args = ["--world", "enu", "--body", "flu", "--fixed-gimbal", "0,-30,0"]
    assert main(["data", "import-bag", str(bag), "--out", str(tmp_path / "c"), *args]) == 0
    r = read_clip(tmp_path / "c").meta[0]
    assert (r["roll"], r["pitch"], r["yaw"]) == pytest.approx((0.0, 10.0, 0.0), abs=1e-9)
    assert (r["pan"], r["tilt"], r["gimbal_roll"]) == (0.0, -30.0, 0.0)


@pytest.mark.parametrize(
    ("option", "frames"),
    [(["--every", "3"], [0, 3, 6, 9, 12, 15, 18]), (["--fps", "5"], list(range(0, 20, 2)))],
)
def test_thinning(tmp_path: Path, flight, option, frames) -> None:
    _ros_flight(flight)
    bag = flight.write(tmp_path / "flight")
    assert main(["data", "import-bag", str(bag), "--out", str(tmp_path / "c"), *option]) == 0
    clip = read_clip(tmp_path / "c")
    assert [r["frame"] for r in clip.meta] == frames
    assert sorted(int(p.stem) for p in (tmp_path / "c" / "frames").iterdir()) == frames


def test_frames_outside_the_navigation_are_left_out(tmp_path: Path, flight, capsys) -> None:
    _ros_flight(flight, skip_nav=[(-1.0, 0.25)])
    bag = flight.write(tmp_path / "flight")
    assert main(["data", "import-bag", str(bag), "--out", str(tmp_path / "c")]) == 0
    assert read_clip(tmp_path / "c").meta[0]["frame"] == 3  # 0.3 s: the first after 0.247 s
    assert "3 frame(s) before the first /ins/fix message left out" in capsys.readouterr().err


def test_problems_one_line_each_exit_1_nothing_written(tmp_path: Path, flight, capsys) -> None:
    """No IMU topic, a 2 s hole in the fixes, image 15 stamped before image 14."""
    _ros_flight(
        flight, seconds=3.0, skip_nav=[(0.5, 2.5)], out_of_order=14, topics=("fix", "joints")
    )
    bag = flight.write(tmp_path / "flight")
    out = tmp_path / "clip"
    assert main(["data", "import-bag", str(bag), "--out", str(out)]) == 1
    cap = capsys.readouterr()
    assert cap.out == ""  # problems are diagnostics: all on stderr, the count last
    lines = cap.err.strip().splitlines()
    assert len(lines) == 4 and lines.pop() == f"3 problem(s) in {bag}; nothing written", lines
    assert all(line.startswith(f"{bag}: ") for line in lines)
    missing, gap, order = sorted(
        lines, key=lambda s: ("is not in the bag" not in s, "no message for" not in s)
    )
    assert "topic /ins/imu" in missing and "is not in the bag" in missing
    assert "--imu-topic" in missing and "/ins/fix [sensor_msgs/msg/NavSatFix]" in missing
    assert "topic /ins/fix" in gap and "no message for 2.02 s" in gap and "frames 5-25" in gap
    assert "topic /camera/image_raw: image 15 is out of order" in order
    assert "Traceback" not in cap.err
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["flight"]


def test_custom_message_type_through_a_mapping_file(tmp_path: Path, flight) -> None:
    from rosbags.typesys import get_types_from_msg

    msgdef = (
        "std_msgs/Header header\nfloat64 lat_deg\nfloat64 lon_deg\nfloat64 height\n"
        "geometry_msgs/Vector3 att_deg\n"
    )
    flight.typestore.register(get_types_from_msg(msgdef, "acme_msgs/msg/Ins"))
    t = flight.t
    for k in range(5):
        ns = NS + k * NS // 10
        flight.image(ns, IMG)
        hdr = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=ns // NS, nanosec=ns % NS), frame_id="ins"
        )
        att = t["geometry_msgs/msg/Vector3"](x=1.0 * k, y=2.0, z=30.0)
        flight.add(
            "/acme/ins",
            "acme_msgs/msg/Ins",
            ns,
            t["acme_msgs/msg/Ins"](
                header=hdr, lat_deg=47.0, lon_deg=11.0 + k * 1e-3, height=900.0, att_deg=att
            ),
        )
    flight.camera_info(NS, 32, 24)
    bag = flight.write(tmp_path / "b", storage="mcap")
    mapping = tmp_path / "acme.yaml"
    mapping.write_text(
        "types:\n  acme_msgs/msg/Ins: acme/Ins.msg\n"
        "position: {topic: /acme/ins, lat: lat_deg, lon: lon_deg, alt: height}\n"
        "attitude: {topic: /acme/ins, roll: att_deg.x, pitch: att_deg.y, yaw: att_deg.z,"
        " unit: deg}\n"
    )
    (tmp_path / "acme").mkdir()
    (tmp_path / "acme" / "Ins.msg").write_text(msgdef)
    args = ["--mapping", str(mapping), "--fixed-gimbal", "0,0,0"]
    assert main(["data", "import-bag", str(bag), "--out", str(tmp_path / "c"), *args]) == 0
    rows = read_clip(tmp_path / "c").meta
    assert [r["lon"] for r in rows] == pytest.approx([11.0 + k * 1e-3 for k in range(5)])
    assert [(r["roll"], r["pitch"], r["yaw"]) for r in rows] == [
        pytest.approx((1.0 * k, 2.0, 30.0)) for k in range(5)
    ]
    assert all(r["alt"] == 900.0 for r in rows)


def test_mapping_file_errors_name_the_key(tmp_path: Path, flight, capsys) -> None:
    _ros_flight(flight, seconds=0.5)
    bag = flight.write(tmp_path / "flight")
    mapping = tmp_path / "m.yaml"
    mapping.write_text("postion: {topic: /ins/fix, lat: latitude, lon: longitude, alt: altitude}\n")
    assert (
        main(
            [
                "data",
                "import-bag",
                str(bag),
                "--out",
                str(tmp_path / "c"),
                "--mapping",
                str(mapping),
            ]
        )
        == 1
    )
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "did you mean 'position'" in err and str(mapping) in err


def test_local_pose_topic_and_vector_gimbal(tmp_path: Path, flight) -> None:
    """An odometry-style PoseStamped in ENU at --origin: (e, n, u) = (100 t, 200 t, 50) m is
    NED (200 t, 100 t, -50); a Vector3Stamped gimbal (x roll, y tilt, z pan) in degrees."""
    from skysense.geometry.pose import Pose

    t = flight.t
    t0 = 3 * NS
    for k in range(6):
        ns = t0 + k * NS // 5
        s = k / 5
        flight.image(ns, IMG)
        hdr = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=ns // NS, nanosec=ns % NS), frame_id="odom"
        )
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=100.0 * s, y=200.0 * s, z=50.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        flight.add(
            "/odom",
            "geometry_msgs/msg/PoseStamped",
            ns,
            t["geometry_msgs/msg/PoseStamped"](header=hdr, pose=pose),
        )
        vec = t["geometry_msgs/msg/Vector3"](x=1.0, y=-12.0, z=33.0)
        flight.add(
            "/gimbal",
            "geometry_msgs/msg/Vector3Stamped",
            ns,
            t["geometry_msgs/msg/Vector3Stamped"](header=hdr, vector=vec),
        )
    flight.camera_info(t0, 32, 24)
    bag = flight.write(tmp_path / "b")
    args = [
        "--pose-topic",
        "/odom",
        "--origin",
        "47.5,11.25,800",
        "--world",
        "enu",
        "--gimbal-topic",
        "/gimbal",
        "--gimbal-unit",
        "deg",
        "--lever-arm",
        "2,0,-1",
    ]
    assert main(["data", "import-bag", str(bag), "--out", str(tmp_path / "c"), *args]) == 0
    clip = read_clip(tmp_path / "c")
    assert (clip.info.origin.lat, clip.info.origin.lon, clip.info.origin.alt) == (47.5, 11.25, 800)
    assert clip.info.lever_arm_body == (2.0, 0.0, -1.0)
    for k, r in enumerate(clip.meta):
        s = k / 5
        p = Pose.from_meta(r, clip.info.origin)  # the INS point, without the lever arm
        np.testing.assert_allclose(p.C, [200.0 * s, 100.0 * s, -50.0], atol=1e-6)
        assert r["yaw"] == pytest.approx(90.0) and r["pitch"] == pytest.approx(0.0, abs=1e-9)
        assert (r["pan"], r["tilt"], r["gimbal_roll"]) == pytest.approx((33.0, -12.0, 1.0))
