"""Clip I/O: ``clip.yaml``, ``meta.csv``, ``truth.yaml`` and the frame and mask files.

This is DESIGN.md's "Clips" section as code, and the only reader of it: ``inspect_clip``
collects every problem (``skysense data check`` prints them), ``read_clip`` raises the first
(``skysense run``, the bag tools, the Python API), so the two cannot disagree. Readers follow
the format, not our renderer's habits: extra meta.csv columns and clip.yaml keys are kept and
ignored, frames may be .png or .jpg, masks and truth are optional.

Opening a clip checks every frame's and mask's header (size, bit depth, completeness) without
decoding it; ``inspect_clip(decode=True)`` decodes them too, for the dataset check. A frame,
mask or declared camera over ``SKYSENSE_MAX_PIXELS`` (``core.limits``) is refused from the
header, so neither a check nor a run decodes it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import yaml

from skysense.core.config import read_yaml
from skysense.core.errors import DataError, SkysenseError
from skysense.core.files import aside_path, write_text_atomic
from skysense.core.limits import check_pixels, pixels_problem
from skysense.core.problems import Problems
from skysense.formats.clip_types import (
    FRAME_SUFFIXES,
    Clip,
    ClipInfo,
    NavAccuracy,
    TruthCloud,
    find_image,
)
from skysense.formats.clip_yaml import CAMERA_KEYS, CLIP_FORMAT, parse_clip_yaml, parse_truth
from skysense.formats.images import check_image_header, probe_image, read_image, read_mask
from skysense.formats.meta_csv import META_COLUMNS, read_meta_csv, scan_meta_csv

__all__ = [
    "CAMERA_KEYS",
    "CLIP_FORMAT",
    "FRAME_SUFFIXES",
    "META_COLUMNS",
    "Clip",
    "ClipInfo",
    "NavAccuracy",
    "TruthCloud",
    "aside_path",
    "clip_terrain_alt_m",
    "clip_time_origin_ns",
    "clip_yaml_dict",
    "inspect_clip",
    "meta_csv_text",
    "parse_clip_yaml",
    "parse_truth",
    "read_clip",
    "read_meta_csv",
    "write_clip_header",
    "write_text_atomic",
]


def _yaml_file(path: Path, probs: Problems) -> object:
    try:
        return read_yaml(path)
    except SkysenseError as exc:
        probs.add(path, exc.message)
        return None


def _image_size(path: Path, decode: bool, mask: bool) -> tuple[int, int]:
    """(width, height) of a frame or mask file from its header (and its pixels when
    ``decode``: what the header cannot tell); raises DataError naming it."""
    head = probe_image(path)
    check_pixels(head.width, head.height, path, "mask" if mask else "frame")
    if not mask:
        check_image_header(head, path)
    if decode:
        img = read_mask(path) if mask else read_image(path)
        return img.shape[1], img.shape[0]
    return head.width, head.height


def _checked_size(path: Path, decode: bool, mask: bool, probs: Problems) -> tuple[int, int] | None:
    """``_image_size``, with an unreadable file recorded as a problem (None) instead of raised."""
    try:
        return _image_size(path, decode, mask=mask)
    except SkysenseError as exc:
        probs.add(path, exc.message)
        return None


def _frame_problems(
    root: Path,
    rows: list[dict],
    lines: list[int],
    size: tuple[int, int] | None,
    decode: bool,
    probs: Problems,
) -> None:
    """Every row's frame present, readable, 8-bit, of the camera's size; masks of its size."""
    if not (root / "frames").is_dir():
        probs.add(root / "frames", "frames/ folder missing")
        return
    for row, lineno in zip(rows, lines, strict=True):
        frame = row["frame"]
        path = find_image(root / "frames", frame)
        if path is None:
            probs.add(
                root / "meta.csv", f"frame {frame}: frames/{frame:06d}.png|jpg missing", lineno
            )
            continue
        wh = _checked_size(path, decode, False, probs)
        if wh is None:
            continue
        w, h = wh
        if size is not None and wh != size:
            probs.add(path, f"frame is {w}x{h} but the camera is {size[0]}x{size[1]}")
        mpath = find_image(root / "masks", frame)
        mwh = None if mpath is None else _checked_size(mpath, decode, True, probs)
        if mwh is not None and mwh != wh:
            probs.add(mpath, f"mask is {mwh[0]}x{mwh[1]} but its frame is {w}x{h}")


def inspect_clip(path: str | Path, decode: bool = False) -> tuple[Clip | None, Problems]:
    """Every problem of a clip folder (or of the folder of a given clip.yaml), and the clip.

    Args:
        path: the clip folder, or its clip.yaml.
        decode: also decode every frame and mask (slow; ``data check``), not only the headers.

    Returns:
        The clip (None when anything is wrong) and the problems (empty when it is fine).
    """
    root = Path(path)
    root = root.parent if root.name == "clip.yaml" else root
    probs = Problems()
    if not root.is_dir():
        probs.add(root, "clip folder not found")
        return None, probs
    yaml_path = root / "clip.yaml"
    info = None
    if not yaml_path.is_file():
        probs.add(yaml_path, "clip.yaml missing")
    else:
        before = len(probs)
        data = _yaml_file(yaml_path, probs)
        if len(probs) == before:
            info = parse_clip_yaml(data, yaml_path, probs)
        cam = info.camera if info is not None else None
        too_big = None if cam is None else pixels_problem(cam.width, cam.height, "camera")
        if too_big is not None:  # before any frame buffer of its size exists
            probs.add(yaml_path, too_big)
    rows, lines = scan_meta_csv(root / "meta.csv", probs)
    size = (info.camera.width, info.camera.height) if info is not None else None
    _frame_problems(root, rows, lines, size, decode, probs)
    truth_path = root / "truth.yaml"
    truth = None
    if truth_path.is_file():
        before = len(probs)
        data = _yaml_file(truth_path, probs)
        if len(probs) == before:
            truth = parse_truth(data, truth_path, probs)
    motion = info.extra.get("truth_motion") if info is not None else None
    if isinstance(motion, str) and not (root / motion).is_file():
        probs.add(yaml_path, f"truth_motion: {motion} missing")
    if probs or info is None:
        return None, probs
    return Clip(root=root, info=info, meta=rows, truth=truth), probs


def read_clip(root: str | Path) -> Clip:
    """Open a clip folder: clip.yaml, meta.csv, the frames' headers and, where present, truth.

    Raises:
        DataError: the first of :func:`inspect_clip`'s problems, naming the file (and line).
    """
    clip, probs = inspect_clip(root)
    probs.raise_first()
    if clip is None:  # unreachable: no problem means a clip
        raise DataError("not a clip", root)
    return clip


def clip_time_origin_ns(clip: Clip) -> int:
    """clip.yaml's optional ``time_origin_ns``: the recording's stamp (ns since the Unix epoch,
    as ROS counts) of t = 0, kept by ``skysense data import-bag``; 0 when absent (the reader
    has checked it is a whole number)."""
    return int(clip.info.extra.get("time_origin_ns", 0))


def clip_terrain_alt_m(clip: Clip) -> float | None:
    """clip.yaml's optional ``terrain_alt_m``: the ground's height (m, the origin's datum) under
    the flight, for the plausibility test of points on the ground; None when absent (the reader
    has checked it is a number in range)."""
    v = clip.info.extra.get("terrain_alt_m")
    return None if v is None else float(v)


def clip_yaml_dict(info: ClipInfo) -> dict:
    """The clip.yaml mapping for ``info`` (the writer's side of parse_clip_yaml)."""
    cam = info.camera
    out = {
        "format": CLIP_FORMAT,
        "fps": float(info.fps),
        "camera": {
            "width": cam.width,
            "height": cam.height,
            "fx": float(cam.fx),
            "fy": float(cam.fy),
            "cx": float(cam.cx),
            "cy": float(cam.cy),
            "dist": [float(v) for v in cam.dist],
        },
        "origin": {"lat": info.origin.lat, "lon": info.origin.lon, "alt": info.origin.alt},
        "lever_arm_body": [float(v) for v in info.lever_arm_body],
        "nav_accuracy": {
            "position_m": float(info.nav_accuracy.position_m),
            "attitude_deg": float(info.nav_accuracy.attitude_deg),
            "time_offset_s": float(info.nav_accuracy.time_offset_s),
        },
    }
    out.update(info.extra)
    return out


def write_clip_header(root: Path, info: ClipInfo, truth: list[TruthCloud] | None) -> None:
    """Write clip.yaml (and truth.yaml when given) into ``root``."""
    write_text_atomic(root / "clip.yaml", yaml.safe_dump(clip_yaml_dict(info), sort_keys=False))
    if truth is not None:
        clouds = [
            {
                "name": c.name,
                "center_ned": [float(v) for v in c.center_ned],
                "size_ned": [float(v) for v in c.size_ned],
            }
            for c in truth
        ]
        write_text_atomic(root / "truth.yaml", yaml.safe_dump({"clouds": clouds}, sort_keys=False))


def meta_csv_text(rows: list[Mapping[str, float]], extra_columns: tuple[str, ...] = ()) -> str:
    """The text of a meta.csv for ``rows`` (the required columns first, then ``extra_columns``)."""
    cols = list(META_COLUMNS) + [c for c in extra_columns if c not in META_COLUMNS]
    lines = [",".join(cols)]
    for row in rows:
        vals = []
        for c in cols:
            v = row.get(c, "")
            vals.append(str(int(v)) if c == "frame" else (repr(float(v)) if v != "" else ""))
        lines.append(",".join(vals))
    return "\n".join(lines) + "\n"
