"""One pass over a bag: frames written as they come, navigation samples kept in memory.

Images are the bulk of a recording, so each is decoded once and written straight into the
staging folder under its index in the image topic (the clip's frame number); PNG and JPEG
payloads of CompressedImage are written as they are. Navigation, gimbal, camera_info and
masks are small and are kept until the end, when they are checked and interpolated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skysense.bags import messages as m
from skysense.bags.camera import camera_from_info, same_camera
from skysense.bags.plan import ImportOptions, Plan
from skysense.bags.problems import ProblemLog
from skysense.bags.roles import read_sample, sample_stamp
from skysense.formats.images import lossy_format
from skysense.geometry.camera import Camera


@dataclass
class FrameFile:
    """One image written to the staging folder.

    Attributes:
        index: its place in the image topic (0-based), the clip's frame number.
        stamp: its stamp, ns.
        path: the written file (None in a check-only pass).
        size: (width, height) in pixels.
    """

    index: int
    stamp: int
    path: Path | None
    size: tuple[int, int]


@dataclass
class Collected:
    """What the pass found (stamps in ns, samples in arrival order; ``first_stamp``: the
    first image's, the zero of the times in messages and of the clip's t)."""

    frames: list[FrameFile] = field(default_factory=list)
    masks: dict[int, bytes] = field(default_factory=dict)
    camera: Camera | None = None
    samples: dict[str, tuple[list[int], list[np.ndarray]]] = field(default_factory=dict)
    images: int = 0
    first_stamp: int | None = None
    thinned: int = 0
    no_value: dict[str, int] = field(default_factory=dict)


class Thinning:
    """Keeps every N-th image, or images at most ``fps`` per second, by stamp."""

    def __init__(self, every: int, fps: float | None) -> None:
        self.every, self.last = every, None
        # a quarter period of slack: 30 Hz stamps jitter, and 10 Hz must still take every third
        self.min_ns = None if fps is None else int(0.75 * m.NS / fps)

    def keep(self, index: int, stamp: int) -> bool:
        """Whether the ``index``-th image (stamped ``stamp``) goes into the clip."""
        if self.min_ns is None:
            return index % self.every == 0
        if self.last is not None and stamp - self.last < self.min_ns:
            return False
        self.last = stamp
        return True


def _image_bytes(msg: object, msgtype: str, encode: bool) -> tuple[bytes, str, tuple[int, int]]:
    """The frame file's bytes and suffix, and the image's (W, H); no bytes unless ``encode``."""
    if msgtype == m.COMPRESSED:
        return m.compressed_payload(msg)
    img = m.image_array(msg)
    return m.encode_png(img) if encode else b"", ".png", (img.shape[1], img.shape[0])


def _mask_png(msg: object, msgtype: str) -> bytes:
    import cv2

    lossy = False
    if msgtype == m.COMPRESSED:
        data, _, _ = m.compressed_payload(msg)
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        lossy = lossy_format(data) is not None  # by content, as formats.images reads masks
    else:
        img = m.image_array(msg)
        img = img if img.ndim == 2 else img[..., 0]
    return m.encode_png(((img >= 128 if lossy else img > 0) * 255).astype(np.uint8))


def collect(
    reader: Any, plan: Plan, staging: Path | None, opts: ImportOptions, log: ProblemLog
) -> Collected:
    """Read every message of the plan's topics once; problems go to ``log``.

    With ``staging`` None nothing is written: the pass only checks (a bag with problems
    found before reading is still read through, so all its problems are listed at once).
    """
    out = Collected(camera=plan.camera)
    out.samples = {role: ([], []) for role in plan.roles}
    by_topic: dict[str, list[str]] = {}
    for role, spec in plan.roles.items():
        by_topic.setdefault(spec.topic, []).append(role)
    conns = [c for c in reader.connections if c.topic in plan.topics()]
    thin = Thinning(opts.every, opts.fps)
    if staging is not None:
        (staging / "frames").mkdir(parents=True, exist_ok=True)
    last_stamp: int | None = None
    for conn, log_ns, raw in reader.messages(connections=conns):
        topic = conn.topic
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as exc:  # rosbags' serde errors: a broken or mistyped message
            log.add(
                f"topic {topic}: a message does not deserialize ({exc})",
                f"topic {topic}: messages that do not deserialize",
            )
            continue
        try:
            stamp = _stamp(msg, log_ns, opts.stamps)
            if topic == plan.image:
                last_stamp = _image(
                    msg, conn.msgtype, stamp, last_stamp, plan, thin, staging, out, log
                )
            if topic == plan.mask:
                out.masks[stamp] = _mask_png(msg, conn.msgtype)
            if topic == plan.camera_info:
                _camera_info(msg, topic, out, log)
            for role in by_topic.get(topic, ()):
                spec = plan.roles[role]
                value = read_sample(spec, msg, conn.msgtype)
                if value is None:
                    out.no_value[role] = out.no_value.get(role, 0) + 1
                    continue
                out.samples[role][0].append(sample_stamp(spec, msg, log_ns))
                out.samples[role][1].append(value)
        except m.MessageError as exc:
            log.add(f"topic {topic}: {exc}", f"topic {topic}: {str(exc)[:60]}")
    return out


def _stamp(msg: object, log_ns: int, how: str) -> int:
    s = None if how == "log" else m.stamp_of(msg)
    return int(log_ns) if s is None else s


def _image(
    msg: object,
    msgtype: str,
    stamp: int,
    last: int | None,
    plan: Plan,
    thin: Thinning,
    staging: Path | None,
    out: Collected,
    log: ProblemLog,
) -> int:
    """Handle one image; returns the latest stamp seen so far."""
    index = out.images
    out.images += 1
    if out.first_stamp is None:
        out.first_stamp = stamp
    if stamp == 0 and last == 0:
        log.add(
            f"topic {plan.image}: image header stamps are zero; --stamps log takes the "
            "bag's receive times instead",
            f"topic {plan.image}: zero stamps",
        )
        return last
    if last is not None and stamp <= last:
        what = "repeats" if stamp == last else "is earlier than"
        t0 = out.first_stamp
        log.add(
            f"topic {plan.image}: image {index} is out of order: its stamp "
            f"(t = {(stamp - t0) / m.NS:.3f} s) {what} the previous image's "
            f"(t = {(last - t0) / m.NS:.3f} s)",
            f"topic {plan.image}: images out of order",
        )
        return last
    if not thin.keep(index, stamp):
        out.thinned += 1
        return stamp
    data, suffix, size = _image_bytes(msg, msgtype, encode=staging is not None)
    path = None
    if staging is not None:
        path = staging / "frames" / f"{index:06d}{suffix}"
        with open(path, "xb") as fh:
            fh.write(data)
    out.frames.append(FrameFile(index, stamp, path, size))
    return stamp


def _camera_info(msg: object, topic: str, out: Collected, log: ProblemLog) -> None:
    cam = camera_from_info(msg)
    if out.camera is None:
        out.camera = cam
    elif not same_camera(out.camera, cam):
        log.add(
            f"topic {topic}: the camera intrinsics change during the recording (a clip "
            "has one camera); cut the bag or give --camera FILE.yaml",
            f"topic {topic}: intrinsics change",
        )
