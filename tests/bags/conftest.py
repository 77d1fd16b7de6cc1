"""Bags for the bag tests, written with rosbags itself (no ROS): small clips and flights.

``FlightBag`` writes what a recorder on a real aircraft would: each message with its own
header stamp and a receive ("log") time, in receive order, so a test can put a stamp out of
order, leave a gap or drop a topic. Messages are built from rosbags' own types here, not from
skysense's builders, so the import is checked against an independent writer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

NS = 1_000_000_000


def _ts():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.LATEST)


def _header(t, ns: int, frame: str = "x"):
    stamp = t["builtin_interfaces/msg/Time"](sec=ns // NS, nanosec=ns % NS)
    return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


@dataclass
class FlightBag:
    """Messages to write: (topic, type, log time ns, message), sorted by log time on write."""

    typestore: object = field(default_factory=_ts)
    messages: list = field(default_factory=list)

    @property
    def t(self):
        return self.typestore.types

    def add(self, topic: str, msgtype: str, ns: int, msg: object, log_ns: int | None = None):
        self.messages.append((topic, msgtype, ns if log_ns is None else log_ns, msg))

    def image(self, ns: int, img: np.ndarray, topic="/camera/image_raw", log_ns=None):
        t = self.t
        ch = 1 if img.ndim == 2 else 3
        msg = t["sensor_msgs/msg/Image"](
            header=_header(t, ns),
            height=img.shape[0],
            width=img.shape[1],
            encoding="mono8" if ch == 1 else "bgr8",
            is_bigendian=0,
            step=img.shape[1] * ch,
            data=np.ascontiguousarray(img, np.uint8).reshape(-1),
        )
        self.add(topic, "sensor_msgs/msg/Image", ns, msg, log_ns)

    def camera_info(self, ns: int, w: int, h: int, f: float = 40.0):
        t = self.t
        k = np.array([f, 0, w / 2, 0, f, h / 2, 0, 0, 1], float)
        msg = t["sensor_msgs/msg/CameraInfo"](
            header=_header(t, ns),
            height=h,
            width=w,
            distortion_model="plumb_bob",
            d=np.zeros(5),
            k=k,
            r=np.eye(3).reshape(-1),
            p=np.hstack([k.reshape(3, 3), np.zeros((3, 1))]).reshape(-1),
            binning_x=0,
            binning_y=0,
            roi=t["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )
        self.add("/camera/camera_info", "sensor_msgs/msg/CameraInfo", ns, msg)

    def fix(self, ns: int, lat: float, lon: float, alt: float, topic="/ins/fix"):
        t = self.t
        msg = t["sensor_msgs/msg/NavSatFix"](
            header=_header(t, ns),
            status=t["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
            latitude=lat,
            longitude=lon,
            altitude=alt,
            position_covariance=np.zeros(9),
            position_covariance_type=0,
        )
        self.add(topic, "sensor_msgs/msg/NavSatFix", ns, msg)

    def imu(self, ns: int, q_xyzw, topic="/ins/imu"):
        t = self.t
        v3 = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        absent = np.zeros(9)
        absent[0] = -1
        x, y, z, w = (float(v) for v in q_xyzw)
        msg = t["sensor_msgs/msg/Imu"](
            header=_header(t, ns),
            orientation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
            orientation_covariance=np.zeros(9),
            angular_velocity=v3,
            angular_velocity_covariance=absent,
            linear_acceleration=v3,
            linear_acceleration_covariance=absent,
        )
        self.add(topic, "sensor_msgs/msg/Imu", ns, msg)

    def joints(self, ns: int, names, positions, topic="/gimbal/joint_states"):
        t = self.t
        msg = t["sensor_msgs/msg/JointState"](
            header=_header(t, ns),
            name=list(names),
            position=np.asarray(positions, float),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        self.add(topic, "sensor_msgs/msg/JointState", ns, msg)

    def write(self, path: Path, storage: str = "sqlite3") -> Path:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        with Writer(path, version=9, storage_plugin=plugin) as w:
            conns = {}
            for topic, msgtype, _, _ in self.messages:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, msgtype, typestore=self.typestore)
            for topic, msgtype, log_ns, msg in sorted(self.messages, key=lambda m: m[2]):
                w.write(conns[topic], log_ns, self.typestore.serialize_cdr(msg, msgtype))
        return path


@pytest.fixture
def flight() -> FlightBag:
    """An empty FlightBag to fill."""
    return FlightBag()


def write_clip(
    root: Path, rows: list[dict], size=(16, 12), extra: dict | None = None, lever=(0.0, 0.0, 0.0)
) -> Path:
    """A small clip with random-noise frames (PNG) and the given meta rows."""
    import cv2

    from skysense.formats.clip import CLIP_FORMAT, meta_csv_text

    (root / "frames").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for r in rows:
        img = rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)
        cv2.imwrite(str(root / "frames" / f"{int(r['frame']):06d}.png"), img)
    header = {
        "format": CLIP_FORMAT,
        "fps": 10,
        "camera": {
            "width": size[0],
            "height": size[1],
            "fx": 20.0,
            "fy": 21.0,
            "cx": 8.0,
            "cy": 6.0,
            "dist": [0.01, -0.002, 0.0, 0.0, 0.0],
        },
        "origin": {"lat": 47.95, "lon": 11.6, "alt": 1500.0},
        "lever_arm_body": list(lever),
        **(extra or {}),
    }
    (root / "clip.yaml").write_text(yaml.safe_dump(header, sort_keys=False))
    (root / "meta.csv").write_text(meta_csv_text(rows))
    return root


@pytest.fixture(scope="session")
def sim_clip(approach_clip) -> Path:
    """``skysense sim clip``: the paper's approach at 250 kt, 16 frames at 2.5 fps, 400x300."""
    return approach_clip("400x300", 16)


@pytest.fixture
def make_clip():
    """``write_clip(root, rows, size=, extra=, lever=)``: a small clip from meta rows."""
    return write_clip
