"""ROS 2 message types and the few message shapes skysense reads and writes.

All messages are rosbags dataclasses from one typestore: the standard ROS 2 types of
rosbags' latest store, plus ``octomap_msgs/msg/Octomap``, which is not a standard type and
is registered here from its .msg text (fields as in octomap_msgs, so RViz and Foxglove
recognise it). Builders take numbers and arrays and return messages; readers take messages
and return numbers and arrays, raising ``MessageError`` with a sentence a user can act on.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

from skysense.core.limits import pixels_problem
from skysense.formats.images import image_size_from_header

NS = 1_000_000_000

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
NAVSATFIX = "sensor_msgs/msg/NavSatFix"
IMU = "sensor_msgs/msg/Imu"
JOINT_STATE = "sensor_msgs/msg/JointState"
VECTOR3 = "geometry_msgs/msg/Vector3Stamped"
QUATERNION = "geometry_msgs/msg/QuaternionStamped"
POSE = "geometry_msgs/msg/PoseStamped"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
OCTOMAP = "octomap_msgs/msg/Octomap"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"

#: octomap_msgs/msg/Octomap (octomap_msgs 2.x), comments left out.
OCTOMAP_MSG = """std_msgs/Header header
bool binary
string id
float64 resolution
int8[] data
"""

#: sensor_msgs/Image encodings a clip can hold: name -> (channels, cv2 conversion to BGR)
ENCODINGS: dict[str, tuple[int, int | None]] = {
    "mono8": (1, None),
    "8UC1": (1, None),
    "bgr8": (3, None),
    "8UC3": (3, None),
    "rgb8": (3, cv2.COLOR_RGB2BGR),
    "bgra8": (4, cv2.COLOR_BGRA2BGR),
    "rgba8": (4, cv2.COLOR_RGBA2BGR),
    "8UC4": (4, cv2.COLOR_BGRA2BGR),
}


class MessageError(ValueError):
    """A message skysense cannot use (the sentence says why)."""


def new_typestore(extra: Mapping[str, str] | None = None) -> Any:
    """A fresh typestore: the standard ROS 2 types, Octomap, and ``extra`` (name -> .msg text).

    Raises:
        MessageError: a definition in ``extra`` does not parse.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.LATEST)
    types = dict(get_types_from_msg(OCTOMAP_MSG, OCTOMAP))
    for name, text in (extra or {}).items():
        try:
            types.update(get_types_from_msg(text, name))
        except Exception as exc:  # rosbags raises its own parse errors
            raise MessageError(f"message definition of {name} does not parse: {exc}") from exc
    ts.register(types)
    return ts


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """The shared writer typestore (standard types and Octomap)."""
    return new_typestore()


def stamp_of(msg: object) -> int | None:
    """A message's ``header.stamp`` in ns, or None when it has no header."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return None
    return int(stamp.sec) * NS + int(stamp.nanosec)


def time_msg(ns: int) -> object:
    """builtin_interfaces/Time of ``ns`` nanoseconds."""
    return typestore().types["builtin_interfaces/msg/Time"](sec=int(ns // NS), nanosec=int(ns % NS))


def header(ns: int, frame_id: str) -> object:
    """std_msgs/Header at ``ns`` in ``frame_id``."""
    return typestore().types["std_msgs/msg/Header"](stamp=time_msg(ns), frame_id=frame_id)


_PATH_PART = re.compile(r"^([A-Za-z_]\w*)(?:\[(\d+)\])?$")


def field(msg: object, path: str) -> Any:
    """The value at a dotted ``path`` (``pose.pose.position.x``, ``position[2]``).

    Raises:
        MessageError: a part of the path is not a field of the message.
    """
    value = msg
    for part in path.split("."):
        m = _PATH_PART.match(part)
        if m is None or not hasattr(value, m.group(1)):
            names = sorted(
                k for k in getattr(value, "__dataclass_fields__", {}) if k != "__msgtype__"
            )
            raise MessageError(f"no field '{path}' ({part!r} not among {names})")
        value = getattr(value, m.group(1))
        if m.group(2) is not None:
            i = int(m.group(2))
            if i >= len(value):
                raise MessageError(f"field '{path}': index {i} out of range ({len(value)} values)")
            value = value[i]
    return value


def image_array(msg: object) -> np.ndarray:
    """A sensor_msgs/Image as an 8-bit (H, W) or (H, W, 3) BGR array (padding rows removed).

    Raises:
        MessageError: an encoding a clip cannot hold (16-bit, float, Bayer) or a short buffer.
    """
    enc = str(msg.encoding)
    if enc not in ENCODINGS:
        raise MessageError(
            f"image encoding '{enc}' is not supported (8-bit: {', '.join(ENCODINGS)})"
        )
    ch, conversion = ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    too_big = pixels_problem(w, h, f"image ({enc})")
    if too_big is not None:  # its copy and conversion would double what the bag holds
        raise MessageError(too_big)
    data = np.asarray(msg.data, np.uint8)
    if step < w * ch or data.size < h * step:
        raise MessageError(
            f"image data too short for {w}x{h} {enc} (step {step}, {data.size} bytes)"
        )
    img = data[: h * step].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
    if conversion is not None:
        return cv2.cvtColor(img, conversion)
    return img[:, :, 0].copy() if ch == 1 else img.copy()


def compressed_payload(msg: object) -> tuple[bytes, str, tuple[int, int]]:
    """A sensor_msgs/CompressedImage as file bytes, their suffix and the image's (W, H).

    PNG and JPEG bytes are kept as they are (no second lossy encoding); a PNG with alpha is
    re-encoded without it, since clip frames have 1 or 3 channels.

    Raises:
        MessageError: another format, bytes that do not decode, not 8 bits, or an image over
            ``SKYSENSE_MAX_PIXELS`` (read from the header, before decoding).
    """
    fmt = str(msg.format).lower()
    suffix = ".png" if "png" in fmt else ".jpg" if ("jpeg" in fmt or "jpg" in fmt) else None
    if suffix is None:
        raise MessageError(f"compressed format '{msg.format}' is not supported (png, jpeg)")
    raw = np.asarray(msg.data, np.uint8)
    size = image_size_from_header(raw.tobytes())
    if size is None:
        raise MessageError(f"compressed image ({msg.format}) does not decode")
    too_big = pixels_problem(*size, f"compressed image ({msg.format})")
    if too_big is not None:  # from the header: decoding it would allocate the pixels first
        raise MessageError(too_big)
    img = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise MessageError(f"compressed image ({msg.format}) does not decode")
    if img.dtype != np.uint8:
        raise MessageError(f"compressed image is {img.dtype}, a clip needs 8-bit frames")
    if img.ndim == 3 and img.shape[2] == 4:
        return (
            encode_png(cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)),
            ".png",
            (img.shape[1], img.shape[0]),
        )
    return raw.tobytes(), suffix, (img.shape[1], img.shape[0])


def encode_png(img: np.ndarray) -> bytes:
    """PNG bytes of an 8-bit image (lossless, so a frame survives a round trip exactly)."""
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise MessageError("image does not encode as PNG")
    return buf.tobytes()


def image_msg(ns: int, frame_id: str, img: np.ndarray) -> object:
    """sensor_msgs/Image (mono8 or bgr8) of an 8-bit (H, W) or (H, W, 3) BGR array."""
    img = np.ascontiguousarray(img, np.uint8)
    ch = 1 if img.ndim == 2 else img.shape[2]
    return typestore().types[IMAGE](
        header=header(ns, frame_id),
        height=img.shape[0],
        width=img.shape[1],
        encoding="mono8" if ch == 1 else "bgr8",
        is_bigendian=0,
        step=img.shape[1] * ch,
        data=img.reshape(-1),
    )


def compressed_msg(ns: int, frame_id: str, payload: bytes, suffix: str) -> object:
    """sensor_msgs/CompressedImage holding a PNG or JPEG file's bytes."""
    return typestore().types[COMPRESSED](
        header=header(ns, frame_id),
        format="png" if suffix == ".png" else "jpeg",
        data=np.frombuffer(payload, np.uint8),
    )


def navsatfix_msg(ns: int, frame_id: str, lat: float, lon: float, alt: float) -> object:
    """sensor_msgs/NavSatFix with a fix (altitude above the WGS84 ellipsoid, as ROS defines)."""
    t = typestore().types
    return t[NAVSATFIX](
        header=header(ns, frame_id),
        status=t["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
        latitude=float(lat),
        longitude=float(lon),
        altitude=float(alt),
        position_covariance=np.zeros(9),
        position_covariance_type=0,
    )


def imu_msg(ns: int, frame_id: str, q_xyzw: np.ndarray) -> object:
    """sensor_msgs/Imu with an orientation only (rates and accelerations marked absent: -1)."""
    t = typestore().types
    absent = np.zeros(9)
    absent[0] = -1.0
    x, y, z, w = (float(v) for v in q_xyzw)
    return t[IMU](
        header=header(ns, frame_id),
        orientation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        orientation_covariance=np.zeros(9),
        angular_velocity=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=absent,
        linear_acceleration=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        linear_acceleration_covariance=absent.copy(),
    )


def joint_state_msg(ns: int, frame_id: str, names: list[str], positions: np.ndarray) -> object:
    """sensor_msgs/JointState with positions (rad) of the named joints."""
    return typestore().types[JOINT_STATE](
        header=header(ns, frame_id),
        name=list(names),
        position=np.asarray(positions, float),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
