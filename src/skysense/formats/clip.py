"""Clip I/O: ``clip.yaml``, ``meta.csv``, ``truth.yaml`` and the frame and mask files.

This is DESIGN.md's "Clips" section as code. Readers follow the format, not our renderer's
habits: extra meta.csv columns are kept and ignored, frames may be .png or .jpg, masks and
truth are optional.
"""

from __future__ import annotations

import csv
import math
import os
import secrets
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from skysense.core.config import read_yaml
from skysense.core.errors import DataError
from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin

CLIP_FORMAT = "skysense-clip/1"
META_COLUMNS = (
    "frame",
    "t",
    "lat",
    "lon",
    "alt",
    "roll",
    "pitch",
    "yaw",
    "pan",
    "tilt",
    "gimbal_roll",
)
FRAME_SUFFIXES = (".png", ".jpg", ".jpeg")
CAMERA_KEYS = ("width", "height", "fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class TruthCloud:
    """One ground-truth cloud volume: an axis-aligned box in the clip's NED frame (m)."""

    name: str
    center_ned: tuple[float, float, float]
    size_ned: tuple[float, float, float]

    @property
    def lo(self) -> np.ndarray:
        """The box's minimum corner (N, E, D)."""
        return np.asarray(self.center_ned) - np.asarray(self.size_ned) / 2.0

    @property
    def hi(self) -> np.ndarray:
        """The box's maximum corner (N, E, D)."""
        return np.asarray(self.center_ned) + np.asarray(self.size_ned) / 2.0

    def corners(self) -> np.ndarray:
        """The eight corners, shape (8, 3)."""
        lo, hi = self.lo, self.hi
        return np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )


@dataclass(frozen=True)
class ClipInfo:
    """The contents of ``clip.yaml``."""

    fps: float
    camera: Camera
    origin: GeoOrigin
    lever_arm_body: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extra: dict = field(default_factory=dict)


@dataclass
class Clip:
    """A clip on disk: its header, metadata rows and optional truth.

    Frames and masks are read lazily (``frame_path``, ``read_frame``) so a long clip opens fast.
    """

    root: Path
    info: ClipInfo
    meta: list[dict[str, float]]
    truth: list[TruthCloud] | None

    def __len__(self) -> int:
        return len(self.meta)

    def frame_path(self, frame: int) -> Path | None:
        """The image file of frame number ``frame`` (any accepted suffix), or None if absent."""
        return _find_image(self.root / "frames", frame)

    def mask_path(self, frame: int) -> Path | None:
        """The ground-truth mask file of frame ``frame``, or None if the clip has none."""
        return _find_image(self.root / "masks", frame)

    @property
    def has_masks(self) -> bool:
        """Whether the clip has a ``masks/`` folder."""
        return (self.root / "masks").is_dir()

    def rows(self) -> Iterator[dict[str, float]]:
        """The meta.csv rows in order."""
        yield from self.meta


def _find_image(folder: Path, frame: int) -> Path | None:
    for suffix in FRAME_SUFFIXES:
        p = folder / f"{frame:06d}{suffix}"
        if p.is_file():
            return p
    return None


def parse_clip_yaml(data: object, path: Path) -> ClipInfo:
    """Validate and parse the contents of a clip.yaml; raises DataError naming key and file."""
    if not isinstance(data, dict):
        raise DataError("clip.yaml must be a mapping", path)
    fmt = data.get("format")
    if fmt != CLIP_FORMAT:
        raise DataError(f"format must be '{CLIP_FORMAT}', got {fmt!r}", path)
    fps = data.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise DataError(f"fps must be a positive number, got {fps!r}", path)
    cam = data.get("camera")
    if not isinstance(cam, dict):
        raise DataError(
            "camera intrinsics missing (camera: {width, height, fx, fy, cx, cy, dist})", path
        )
    for key in CAMERA_KEYS:
        v = cam.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise DataError(f"camera.{key} must be a number, got {v!r}", path)
    dist = cam.get("dist", [0, 0, 0, 0, 0])
    if not isinstance(dist, list) or not all(isinstance(v, (int, float)) for v in dist):
        raise DataError(f"camera.dist must be a list of numbers, got {dist!r}", path)
    try:
        camera = Camera(
            int(cam["width"]),
            int(cam["height"]),
            float(cam["fx"]),
            float(cam["fy"]),
            float(cam["cx"]),
            float(cam["cy"]),
            tuple(float(v) for v in dist),
        )
    except Exception as exc:  # ConfigError from the camera's own checks
        raise DataError(f"camera: {exc}", path) from exc
    org = data.get("origin")
    if not isinstance(org, dict) or not all(
        isinstance(org.get(k), (int, float)) for k in ("lat", "lon", "alt")
    ):
        raise DataError("origin must be a mapping with numeric lat, lon, alt", path)
    if not (-90 <= org["lat"] <= 90 and -180 <= org["lon"] <= 360):
        raise DataError(f"origin lat/lon out of range: {org!r}", path)
    lever = data.get("lever_arm_body", [0.0, 0.0, 0.0])
    if (
        not isinstance(lever, list)
        or len(lever) != 3
        or not all(isinstance(v, (int, float)) for v in lever)
    ):
        raise DataError(f"lever_arm_body must be three numbers, got {lever!r}", path)
    known = {"format", "fps", "camera", "origin", "lever_arm_body"}
    return ClipInfo(
        fps=float(fps),
        camera=camera,
        origin=GeoOrigin(float(org["lat"]), float(org["lon"]), float(org["alt"])),
        lever_arm_body=tuple(float(v) for v in lever),
        extra={k: v for k, v in data.items() if k not in known},
    )


def clip_time_origin_ns(clip: Clip) -> int:
    """clip.yaml's optional ``time_origin_ns``: the recording's stamp (ns since the Unix epoch,
    as ROS counts) of t = 0, kept by ``skysense data import-bag``; 0 when absent.

    Raises:
        DataError: the key holds something other than a whole number.
    """
    v = clip.info.extra.get("time_origin_ns", 0)
    if isinstance(v, bool) or not isinstance(v, int):
        raise DataError(f"time_origin_ns must be a whole number of ns, got {v!r}",
                        clip.root / "clip.yaml")
    return v


def read_meta_csv(path: Path) -> list[dict[str, float]]:
    """Read meta.csv: required columns checked, values parsed as floats (NaN where empty/bad).

    Rows with NaN are kept: the pipeline skips such frames and counts them. ``frame`` must
    be an integer in every row.
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            missing = [c for c in META_COLUMNS if c not in header]
            if missing:
                raise DataError(f"missing columns {missing} (header: {header})", path)
            rows = []
            for lineno, raw in enumerate(reader, start=2):
                row: dict[str, float] = {}
                for key, text in raw.items():
                    if key is None:
                        continue
                    try:
                        row[key] = float(text) if text not in (None, "") else math.nan
                    except ValueError:
                        row[key] = math.nan
                f = row.get("frame", math.nan)
                if not math.isfinite(f) or f != int(f) or f < 0:
                    raise DataError(
                        f"line {lineno}: frame must be a non-negative integer, "
                        f"got {raw.get('frame')!r}",
                        path,
                    )
                row["frame"] = int(f)
                rows.append(row)
    except OSError as exc:
        raise DataError(f"cannot read: {exc}", path) from exc
    except UnicodeDecodeError as exc:
        raise DataError("not a text file", path) from exc
    return rows


def check_meta_times(rows: list[Mapping[str, float]], path: Path) -> None:
    """Raise DataError if the finite timestamps are not strictly increasing."""
    last = -math.inf
    for i, row in enumerate(rows):
        t = row.get("t", math.nan)
        if not math.isfinite(t):
            continue
        if t <= last:
            raise DataError(f"line {i + 2}: time {t} does not increase (previous {last})", path)
        last = t


def parse_truth(data: object, path: Path) -> list[TruthCloud]:
    """Validate and parse truth.yaml's ``clouds`` list."""
    if not isinstance(data, dict) or not isinstance(data.get("clouds"), list):
        raise DataError("truth.yaml must hold 'clouds: [...]'", path)
    clouds = []
    for i, c in enumerate(data["clouds"]):
        if not isinstance(c, dict):
            raise DataError(f"clouds[{i}] must be a mapping", path)
        vals = []
        for key in ("center_ned", "size_ned"):
            v = c.get(key)
            if (
                not isinstance(v, list)
                or len(v) != 3
                or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    for x in v
                )
            ):
                raise DataError(f"clouds[{i}].{key} must be three numbers, got {v!r}", path)
            vals.append(tuple(float(x) for x in v))
        if any(s <= 0 for s in vals[1]):
            raise DataError(f"clouds[{i}].size_ned must be positive, got {list(vals[1])}", path)
        clouds.append(TruthCloud(str(c.get("name", f"cloud{i}")), vals[0], vals[1]))
    return clouds


def read_clip(root: str | Path) -> Clip:
    """Open a clip folder: clip.yaml, meta.csv and, where present, truth.yaml.

    Raises:
        DataError: a missing or invalid clip.yaml or meta.csv, backward timestamps, a bad truth.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError("clip folder not found", root)
    info = parse_clip_yaml(_read_yaml_data(root / "clip.yaml"), root / "clip.yaml")
    meta_path = root / "meta.csv"
    if not meta_path.is_file():
        raise DataError("meta.csv missing", meta_path)
    meta = read_meta_csv(meta_path)
    check_meta_times(meta, meta_path)
    truth_path = root / "truth.yaml"
    truth = parse_truth(_read_yaml_data(truth_path), truth_path) if truth_path.is_file() else None
    return Clip(root=root, info=info, meta=meta, truth=truth)


def _read_yaml_data(path: Path) -> object:
    try:
        return read_yaml(path)
    except Exception as exc:
        raise DataError(getattr(exc, "message", str(exc)), path) from exc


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
    }
    out.update(info.extra)
    return out


def aside_path(path: Path, suffix: str = ".tmp") -> Path:
    """A fresh hidden name next to ``path`` to write to before moving into place.

    Not ``mkstemp``: its files are private (0o600), and a report or a clip moved into place
    from one would not be readable by others; files opened by name get the usual umask mode.
    """
    return path.parent / f".{path.name}.{secrets.token_hex(6)}{suffix}"


def write_text_atomic(path: Path, text: str) -> None:
    """Write a text file aside and move it into place, so a reader never sees half of it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = aside_path(path)
    try:
        with open(tmp, "x", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
