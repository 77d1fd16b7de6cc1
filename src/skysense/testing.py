"""Inputs that skysense's tests and benchmarks/bench_faults.py both build (as numpy.testing
serves numpy's): a PNG of any size made without its pixels, a minimal ROS 2 bag around a few
compressed images, a bag whose skysense metadata is edited, and an ONNX model that declares a
huge input. Not used by any command.
"""

from __future__ import annotations

import shutil
import struct
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import yaml

#: the stamp of the first message of ``image_bag``, ns
BAG_T0_NS = 1_700_000_000 * 10**9


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def zero_png(width: int, height: int, colour: int = 2) -> bytes:
    """A valid 8-bit PNG of zeros (colour 2: RGB, 0: grey) without building its pixels: a
    30000x30000 one is 2.6 MB and takes a second, where its pixels would take 2.7 GB.

    Hand-written (no library writes a PNG without its pixels): the IDAT stream is one
    raw-deflate block of whole zero rows, ended with a sync flush so it can be repeated (its
    back-references stay inside it), then the rest rows, an empty final block and the Adler-32
    of all-zero data (A = 1, B = length mod 65521).
    """
    row = 1 + width * (3 if colour == 2 else 1)  # filter byte + samples
    per = max(1, (1 << 20) // row)
    full, rest = divmod(height, per)

    def block(rows: int) -> bytes:
        c = zlib.compressobj(9, zlib.DEFLATED, -15)
        return c.compress(bytes(row * rows)) + c.flush(zlib.Z_SYNC_FLUSH) if rows else b""

    adler = (((row * height) % 65521) << 16) | 1
    idat = b"\x78\xda" + block(per) * full + block(rest) + b"\x03\x00" + struct.pack(">I", adler)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat)
            + _chunk(b"IEND", b""))


def image_bag(path: Path, images: Sequence[bytes], topic: str = "/cam/compressed") -> Path:
    """A ROS 2 bag (written by rosbags) of PNG ``images`` as CompressedImage on ``topic`` at
    10 Hz, with what an import needs beside them: a 32x24 camera's CameraInfo, and a NavSatFix
    and an Imu (level, heading east) at 20 Hz from 50 ms before the first image to 550 ms.
    Returns ``path``."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    t = ts.types
    t0 = BAG_T0_NS

    def hdr(ns: int):
        stamp = t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id="x")

    k = np.array([40.0, 0, 16, 0, 40, 12, 0, 0, 1])
    v3 = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    roi = t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                do_rectify=False)
    info = t["sensor_msgs/msg/CameraInfo"](
        header=hdr(t0), height=24, width=32, distortion_model="plumb_bob", d=np.zeros(5), k=k,
        r=np.eye(3).reshape(-1), p=np.hstack([k.reshape(3, 3), np.zeros((3, 1))]).reshape(-1),
        binning_x=0, binning_y=0, roi=roi)
    msgs = [("/camera/camera_info", "sensor_msgs/msg/CameraInfo", t0, info)]
    for i in range(-1, 12):
        ns = t0 + i * 5 * 10**7
        msgs.append(("/ins/fix", "sensor_msgs/msg/NavSatFix", ns, t["sensor_msgs/msg/NavSatFix"](
            header=hdr(ns), status=t["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
            latitude=47.9 + 1e-5 * i, longitude=11.6, altitude=1500.0,
            position_covariance=np.zeros(9), position_covariance_type=0)))
        msgs.append(("/ins/imu", "sensor_msgs/msg/Imu", ns, t["sensor_msgs/msg/Imu"](
            header=hdr(ns), orientation=t["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=0.7071068, w=0.7071068),
            orientation_covariance=np.zeros(9), angular_velocity=v3,
            angular_velocity_covariance=np.zeros(9), linear_acceleration=v3,
            linear_acceleration_covariance=np.zeros(9))))
    for i, png in enumerate(images):
        ns = t0 + i * 10**8
        msgs.append((topic, "sensor_msgs/msg/CompressedImage", ns + 1000,
                     t["sensor_msgs/msg/CompressedImage"](
                         header=hdr(ns), format="png", data=np.frombuffer(png, np.uint8))))
    with Writer(path, version=9) as w:
        conns = {}
        for name, kind, ns, msg in sorted(msgs, key=lambda m: m[2]):
            if name not in conns:
                conns[name] = w.add_connection(name, kind, typestore=ts)
            w.write(conns[name], ns, ts.serialize_cdr(msg, kind))
    return path


def edited_bag(src: Path, dst: Path, change: Callable[[dict], object]) -> Path:
    """A copy of the bag ``src`` at ``dst`` whose metadata.yaml's skysense block (the
    ``custom_data`` that ``skysense data export-bag`` writes) went through ``change``."""
    shutil.copytree(src, dst)
    path = dst / "metadata.yaml"
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    info = doc["rosbag2_bagfile_information"]
    block = yaml.safe_load(info["custom_data"]["skysense"])
    change(block)
    info["custom_data"]["skysense"] = yaml.safe_dump(block, sort_keys=False)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return dst


def huge_input_onnx(path: Path, side: int = 65536) -> Path:
    """An ONNX model of two constants (the two outputs of the model contract) whose input is
    declared 1x3x``side``x``side``: a runtime that allocates its input buffer from the
    declared shape asks for 1x3x65536x65536 floats = 48 GiB. Needs the ``onnx`` package."""
    import onnx
    from onnx import TensorProto, helper

    def const(name: str, shape: list[int]):
        value = helper.make_tensor(name + "_v", TensorProto.FLOAT, shape,
                                   np.zeros(int(np.prod(shape)), np.float32))
        return helper.make_node("Constant", [], [name], value=value)

    graph = helper.make_graph(
        [const("output0", [1, 37, 4]), const("output1", [1, 32, 2, 2])], "huge",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, side, side])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 37, 4]),
         helper.make_tensor_value_info("output1", TensorProto.FLOAT, [1, 32, 2, 2])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path
