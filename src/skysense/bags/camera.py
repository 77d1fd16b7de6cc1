"""Camera intrinsics between sensor_msgs/CameraInfo, calibration files and ``Camera``.

ROS's ``plumb_bob`` (k1, k2, t1, t2, k3) and ``rational_polynomial`` (k1 … k6 after the
tangential pair) are OpenCV's coefficient orders, so they carry over unchanged; other models
(``equidistant`` fisheye and the like) are refused rather than read wrongly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skysense.bags.messages import CAMERA_INFO, MessageError, header, typestore
from skysense.core.config import read_yaml
from skysense.core.errors import ConfigError, DataError
from skysense.geometry.camera import Camera

DISTORTION_MODELS = ("plumb_bob", "rational_polynomial", "")


def _camera(width: int, height: int, k: list[float], dist: list[float]) -> Camera:
    try:
        return Camera(int(width), int(height), k[0], k[4], k[2], k[5], tuple(dist) or (0.0,) * 5)
    except ConfigError as exc:
        raise MessageError(str(exc.message)) from exc


def camera_from_info(msg: object) -> Camera:
    """A Camera from a sensor_msgs/CameraInfo.

    Raises:
        MessageError: a distortion model other than plumb_bob / rational_polynomial, or
            intrinsics that are not a camera (zero focal length, no size).
    """
    model = str(msg.distortion_model)
    if model not in DISTORTION_MODELS:
        raise MessageError(
            f"distortion model '{model}' is not supported (plumb_bob, rational_polynomial)"
        )
    d = [float(v) for v in np.asarray(msg.d, float)]
    if len(d) not in (0, 4, 5, 8):
        raise MessageError(f"{len(d)} distortion coefficients; 4, 5 or 8 expected")
    if int(msg.binning_x) > 1 or int(msg.binning_y) > 1:
        raise MessageError("binned camera_info is not supported (binning_x/y > 1)")
    return _camera(msg.width, msg.height, [float(v) for v in np.asarray(msg.k, float)], d)


def camera_info_msg(ns: int, frame_id: str, cam: Camera) -> object:
    """sensor_msgs/CameraInfo of a Camera (no rectification: R = I, P = [K | 0])."""
    t = typestore().types
    d = np.asarray(cam.dist, float)
    k = cam.K.reshape(-1)
    p = np.hstack([cam.K, np.zeros((3, 1))]).reshape(-1)
    return t[CAMERA_INFO](
        header=header(ns, frame_id),
        height=cam.height,
        width=cam.width,
        distortion_model="rational_polynomial" if len(d) == 8 else "plumb_bob",
        d=d,
        k=k,
        r=np.eye(3).reshape(-1),
        p=p,
        binning_x=0,
        binning_y=0,
        roi=t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def same_camera(a: Camera, b: Camera) -> bool:
    """Whether two intrinsics agree (to 1e-9 relative: a repeated CameraInfo may round)."""
    va = np.array([a.width, a.height, a.fx, a.fy, a.cx, a.cy, *a.dist], float)
    vb = np.array([b.width, b.height, b.fx, b.fy, b.cx, b.cy, *b.dist], float)
    return va.shape == vb.shape and bool(np.allclose(va, vb, rtol=1e-9, atol=1e-12))


def camera_from_yaml(path: Path) -> Camera:
    """Intrinsics from a YAML file: a ROS calibration file (``image_width``,
    ``camera_matrix``, ``distortion_coefficients``), a clip.yaml, or its ``camera`` mapping.

    Raises:
        DataError: the file is none of these or its numbers are not a camera.
    """
    data = read_yaml(path)
    if isinstance(data, dict) and isinstance(data.get("camera"), dict):
        data = data["camera"]
    try:
        if isinstance(data, dict) and "camera_matrix" in data:
            k = [float(v) for v in data["camera_matrix"]["data"]]
            model = str(data.get("distortion_model", "plumb_bob"))
            if model not in DISTORTION_MODELS:
                raise MessageError(f"distortion model '{model}' is not supported")
            dist = [float(v) for v in (data.get("distortion_coefficients") or {}).get("data", [])]
            return _camera(data["image_width"], data["image_height"], k, dist)
        if isinstance(data, dict) and "fx" in data:
            k = [
                float(data["fx"]),
                0.0,
                float(data["cx"]),
                0.0,
                float(data["fy"]),
                float(data["cy"]),
            ]
            return _camera(
                data["width"], data["height"], k, [float(v) for v in data.get("dist", [])]
            )
    except MessageError as exc:
        raise DataError(str(exc), path) from exc
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise DataError(f"camera file: bad or missing value ({exc})", path) from exc
    raise DataError(
        "not a camera file: expected a ROS calibration YAML (image_width, image_height, "
        "camera_matrix, distortion_coefficients) or width/height/fx/fy/cx/cy/dist",
        path,
    )
