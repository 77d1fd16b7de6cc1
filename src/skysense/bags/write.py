"""``export_bag``: a clip as a ROS 2 bag, as the flight's recorder would have written it.

Per frame, at ``time_origin_ns + t`` (ns): the image (sensor_msgs/Image, or the frame file's
own PNG/JPEG bytes as CompressedImage), its CameraInfo, the INS fix (NavSatFix) and attitude
(Imu orientation), the gimbal joints (JointState, rad) and, where the clip has one, the mask.
Attitudes and gimbal angles are written in the chosen conventions. The clip's header and
truth go into the bag's metadata (``io.write_metadata``), so ``import_bag`` restores them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from skysense.bags import messages as m
from skysense.bags.camera import camera_info_msg
from skysense.bags.conventions import Conventions, quaternions
from skysense.bags.io import bag_writer, write_metadata
from skysense.bags.plan import DEFAULT_TOPICS
from skysense.formats.clip import Clip, clip_time_origin_ns, clip_yaml_dict, read_clip
from skysense.geometry.frames import body_to_ned

#: header frame ids of the exported messages
FRAMES = {"image": "camera_optical", "position": "ins", "attitude": "base_link", "gimbal": "gimbal"}
GIMBAL_JOINTS = ("pan", "tilt", "roll")


@dataclass
class ExportSummary:
    """What ``export_bag`` wrote: the bag, its frame count and its topics (role -> name)."""

    out: Path
    frames: int
    topics: dict[str, str]


def _topics(compressed: bool, has_masks: bool) -> dict[str, str]:
    t = {k: DEFAULT_TOPICS[k] for k in ("image", "camera_info", "position", "attitude", "gimbal")}
    if has_masks:
        t["mask"] = DEFAULT_TOPICS["mask"]
    if compressed:
        t["image"] += "/compressed"
        if has_masks:
            t["mask"] += "/compressed"
    return t


def export_bag(
    clip_dir: str | Path,
    out: str | Path,
    conventions: Conventions | None = None,
    storage: str = "sqlite3",
    compressed: bool = False,
) -> ExportSummary:
    """Write a clip as a rosbag2 folder (written aside, then moved into place).

    Args:
        clip_dir: the clip.
        out: the bag folder to create (must not exist).
        conventions: the attitude / gimbal axes to write (default DESIGN.md's NED/FRD).
        storage: ``sqlite3`` or ``mcap``.
        compressed: images as CompressedImage holding the frame files' bytes.

    Raises:
        DataError: an unreadable clip, or ``out`` exists.
    """
    clip = read_clip(clip_dir)
    conv = conventions or Conventions()
    t0 = clip_time_origin_ns(clip)
    topics = _topics(compressed, clip.has_masks)
    img_type = m.COMPRESSED if compressed else m.IMAGE
    types = {
        "image": img_type,
        "camera_info": m.CAMERA_INFO,
        "position": m.NAVSATFIX,
        "attitude": m.IMU,
        "gimbal": m.JOINT_STATE,
        "mask": img_type,
    }
    ts = m.typestore()
    frames = 0
    with bag_writer(Path(out), storage) as writer:
        conns = {
            role: writer.add_connection(topic, types[role], typestore=ts)
            for role, topic in topics.items()
        }
        write_metadata(
            writer,
            {
                "clip": clip_yaml_dict(clip.info),
                "truth": None
                if clip.truth is None
                else [
                    {"name": c.name, "center_ned": list(c.center_ned), "size_ned": list(c.size_ned)}
                    for c in clip.truth
                ],
                "time_origin_ns": t0,
                "conventions": conv.label(),
                "topics": topics,
            },
        )
        for row in clip.meta:
            if not math.isfinite(row.get("t", math.nan)):
                continue
            ns = t0 + round(row["t"] * m.NS)
            for role, msg in _row_messages(clip, row, ns, conv, compressed):
                writer.write(conns[role], ns, ts.serialize_cdr(msg, types[role]))
                frames += role == "image"
    return ExportSummary(Path(out), frames, topics)


def _row_messages(clip: Clip, row: dict, ns: int, conv: Conventions, compressed: bool):
    """The (role, message) pairs of one meta.csv row (values that are NaN are left out)."""
    frame = int(row["frame"])
    img = _frame_message(clip.frame_path(frame), ns, compressed, mask=False)
    if img is not None:
        yield "image", img
        yield "camera_info", camera_info_msg(ns, FRAMES["image"], clip.info.camera)
    if clip.has_masks:
        mask = _frame_message(clip.mask_path(frame), ns, compressed, mask=True)
        if mask is not None:
            yield "mask", mask
    if all(math.isfinite(row[k]) for k in ("lat", "lon", "alt")):
        yield (
            "position",
            m.navsatfix_msg(ns, FRAMES["position"], row["lat"], row["lon"], row["alt"]),
        )
    if all(math.isfinite(row[k]) for k in ("roll", "pitch", "yaw")):
        r_wb = conv.r_wb(body_to_ned(row["roll"], row["pitch"], row["yaw"]))
        yield "attitude", m.imu_msg(ns, FRAMES["attitude"], quaternions(r_wb[None])[0])
    angles = [row.get(k, 0.0) for k in ("pan", "tilt", "gimbal_roll")]
    if all(math.isfinite(a) for a in angles):
        pan, tilt, roll = conv.gimbal(*np.radians(angles))
        yield (
            "gimbal",
            m.joint_state_msg(
                ns, FRAMES["gimbal"], list(GIMBAL_JOINTS), np.array([pan, tilt, roll], float)
            ),
        )


def _frame_message(path: Path | None, ns: int, compressed: bool, mask: bool) -> object | None:
    """An image or mask file as a message, or None when the file is missing or unreadable."""
    if path is None:
        return None
    if compressed and not mask:
        return m.compressed_msg(
            ns,
            FRAMES["image"],
            path.read_bytes(),
            path.suffix.lower() if path.suffix.lower() == ".png" else ".jpg",
        )
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint8:
        return None
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if mask:
        img = ((img if img.ndim == 2 else img[..., 0]) > 0).astype(np.uint8) * 255
        if compressed:
            return m.compressed_msg(ns, FRAMES["image"], m.encode_png(img), ".png")
    return m.image_msg(ns, FRAMES["image"], img)
