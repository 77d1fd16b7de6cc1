"""``skysense data check CLIP``: a clip checked against the format (DESIGN.md "Clips").

Clips recorded or rendered by other tools are checked too, so only the format counts, not
our renderer's habits: extra meta.csv columns and clip.yaml keys are allowed, frames may be
PNG or JPEG, masks/ and truth.yaml are optional, masks may be missing for some frames, and an
empty meta.csv cell is allowed (the pipeline skips and counts such frames; a cell that is
not a number is a problem). Checked: clip.yaml keys and values, meta.csv header and
columns, integer non-negative unique ``frame``, strictly increasing ``t``, every row's frame
present, readable, 8-bit with 1 or 3 channels and of the camera's size, masks of the frame's
size, truth boxes with three finite numbers each and positive sizes.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from skysense.core.config import read_yaml
from skysense.core.errors import SkysenseError
from skysense.datasets.images import read_image, read_mask
from skysense.datasets.problems import Problem
from skysense.formats.clip import (
    CAMERA_KEYS,
    CLIP_FORMAT,
    FRAME_SUFFIXES,
    META_COLUMNS,
    parse_clip_yaml,
)


def _is_num(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _camera_problems(cam: object, path: Path) -> tuple[list[Problem], tuple[int, int] | None]:
    if not isinstance(cam, dict):
        return [
            Problem(path, "camera missing (camera: {width, height, fx, fy, cx, cy, dist})")
        ], None
    probs = [
        Problem(path, f"camera.{k} must be a number, got {cam.get(k)!r}")
        for k in CAMERA_KEYS
        if not _is_num(cam.get(k))
    ]
    probs += [
        Problem(path, f"camera.{k} must be positive, got {cam[k]!r}")
        for k in ("width", "height", "fx", "fy")
        if _is_num(cam.get(k)) and cam[k] <= 0
    ]
    probs += [
        Problem(path, f"camera.{k} must be a whole number, got {cam[k]!r}")
        for k in ("width", "height")
        if _is_num(cam.get(k)) and cam[k] != int(cam[k])
    ]
    dist = cam.get("dist", [0, 0, 0, 0, 0])
    if not (isinstance(dist, list) and all(_is_num(v) for v in dist) and len(dist) in (4, 5, 8)):
        probs.append(Problem(path, f"camera.dist must be 4, 5 or 8 numbers, got {dist!r}"))
    size = None
    if _is_num(cam.get("width")) and _is_num(cam.get("height")):
        size = (int(cam["width"]), int(cam["height"]))
    return probs, size


def _check_clip_yaml(path: Path) -> tuple[list[Problem], tuple[int, int] | None]:
    """Problems in clip.yaml, and the camera's (width, height) where readable."""
    if not path.is_file():
        return [Problem(path, "clip.yaml missing")], None
    try:
        data = read_yaml(path)
    except SkysenseError as exc:
        return [Problem(path, exc.message)], None
    if not isinstance(data, dict):
        return [Problem(path, "clip.yaml must be a mapping")], None
    probs = []
    if data.get("format") != CLIP_FORMAT:
        probs.append(Problem(path, f"format must be '{CLIP_FORMAT}', got {data.get('format')!r}"))
    fps = data.get("fps")
    if not _is_num(fps) or fps <= 0:
        probs.append(Problem(path, f"fps must be a positive number, got {fps!r}"))
    cam_probs, size = _camera_problems(data.get("camera"), path)
    probs += cam_probs
    org = data.get("origin")
    if not isinstance(org, dict) or not all(_is_num(org.get(k)) for k in ("lat", "lon", "alt")):
        probs.append(Problem(path, f"origin must hold numeric lat, lon, alt, got {org!r:.80}"))
    elif not (-90 <= org["lat"] <= 90 and -180 <= org["lon"] <= 360):
        probs.append(
            Problem(path, f"origin lat/lon out of range: lat {org['lat']}, lon {org['lon']}")
        )
    lever = data.get("lever_arm_body", [0, 0, 0])
    if not isinstance(lever, list) or len(lever) != 3 or not all(_is_num(v) for v in lever):
        probs.append(Problem(path, f"lever_arm_body must be three numbers, got {lever!r:.60}"))
    if not probs:  # whatever the format reader still refuses
        try:
            parse_clip_yaml(data, path)
        except SkysenseError as exc:
            probs.append(Problem(path, exc.message))
    return probs, size


class _MetaScan:
    """Row-by-row meta.csv checks: numbers, frame numbers, strictly increasing time."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path, self.width = path, len(header)
        self.col = {c: header.index(c) for c in META_COLUMNS}
        self.problems: list[Problem] = []
        self.frames: list[tuple[int, int]] = []
        self.seen: dict[int, int] = {}
        self.last_t, self.last_line = -math.inf, 0

    def _bad(self, message: str, lineno: int) -> None:
        self.problems.append(Problem(self.path, message, lineno))

    def row(self, row: list[str], lineno: int) -> None:
        if len(row) < self.width:
            self._bad(f"{len(row)} cells, the header has {self.width}", lineno)
            return
        vals = {}
        for c, i in self.col.items():
            text = row[i].strip()
            try:
                vals[c] = float(text) if text else math.nan
            except ValueError:
                self._bad(f"{c} is not a number: {text[:20]!r}", lineno)
                vals[c] = math.nan
        f = vals["frame"]
        if not math.isfinite(f) or f != int(f) or f < 0:
            self._bad(
                f"frame must be a non-negative integer, got {row[self.col['frame']]!r}", lineno
            )
        else:
            if int(f) in self.seen:
                self._bad(f"frame {int(f)} repeated (first on line {self.seen[int(f)]})", lineno)
            self.seen.setdefault(int(f), lineno)
            self.frames.append((int(f), lineno))
        t = vals["t"]
        if math.isfinite(t):
            if t <= self.last_t:
                self._bad(
                    f"time {t:g} does not increase (line {self.last_line}: {self.last_t:g})", lineno
                )
            self.last_t, self.last_line = t, lineno


def _check_meta(path: Path) -> tuple[list[Problem], list[tuple[int, int]]]:
    """Problems in meta.csv, and (frame, line) of every row with a valid frame number."""
    if not path.is_file():
        return [Problem(path, "meta.csv missing")], []
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if not header:
                return [Problem(path, "empty file: a header row is required", 1)], []
            header = [h.strip() for h in header]
            missing = [c for c in META_COLUMNS if c not in header]
            if missing:
                msg = f"missing columns {', '.join(missing)} (header: {','.join(header)})"
                return [Problem(path, msg, 1)], []
            scan = _MetaScan(path, header)
            for lineno, row in enumerate(reader, start=2):
                if row and any(cell.strip() for cell in row):
                    scan.row(row, lineno)
    except UnicodeDecodeError:
        return [Problem(path, "not a UTF-8 text file")], []
    except (OSError, csv.Error) as exc:
        return [Problem(path, f"cannot read: {exc}")], []
    if not scan.frames and not scan.problems:
        scan.problems.append(Problem(path, "no rows"))
    return scan.problems, scan.frames


def _find_frame(folder: Path, frame: int) -> Path | None:
    for suffix in FRAME_SUFFIXES:
        p = folder / f"{frame:06d}{suffix}"
        if p.is_file():
            return p
    return None


def _check_frames(
    root: Path, meta_path: Path, frames: list[tuple[int, int]], cam_size: tuple[int, int] | None
) -> list[Problem]:
    probs = []
    for frame, lineno in frames:
        img_path = _find_frame(root / "frames", frame)
        if img_path is None:
            probs.append(
                Problem(meta_path, f"frame {frame}: frames/{frame:06d}.png|jpg missing", lineno)
            )
            continue
        try:
            img = read_image(img_path)
        except SkysenseError as exc:
            probs.append(Problem(img_path, exc.message))
            continue
        h, w = img.shape[:2]
        if cam_size is not None and (w, h) != cam_size:
            probs.append(
                Problem(img_path, f"frame is {w}x{h} but the camera is {cam_size[0]}x{cam_size[1]}")
            )
        mask_path = _find_frame(root / "masks", frame)
        if mask_path is None:
            continue
        try:
            m = read_mask(mask_path)
        except SkysenseError as exc:
            probs.append(Problem(mask_path, exc.message))
            continue
        if m.shape != (h, w):
            probs.append(
                Problem(mask_path, f"mask is {m.shape[1]}x{m.shape[0]} but its frame is {w}x{h}")
            )
    return probs


def _check_truth(path: Path) -> list[Problem]:
    if not path.is_file():
        return []
    try:
        data = read_yaml(path)
    except SkysenseError as exc:
        return [Problem(path, exc.message)]
    if not isinstance(data, dict) or not isinstance(data.get("clouds"), list):
        return [Problem(path, "truth.yaml must hold 'clouds: [...]'")]
    probs = []
    for i, c in enumerate(data["clouds"]):
        if not isinstance(c, dict):
            probs.append(Problem(path, f"clouds[{i}] must be a mapping"))
            continue
        for key in ("center_ned", "size_ned"):
            v = c.get(key)
            if not isinstance(v, list) or len(v) != 3 or not all(_is_num(x) for x in v):
                probs.append(
                    Problem(path, f"clouds[{i}].{key} must be three numbers, got {v!r:.60}")
                )
            elif key == "size_ned" and any(x <= 0 for x in v):
                probs.append(Problem(path, f"clouds[{i}].size_ned must be positive, got {v}"))
    return probs


def check_clip(path: str | Path) -> list[Problem]:
    """Every problem in a clip folder (or the folder of a given clip.yaml); empty when fine."""
    root = Path(path)
    if root.name == "clip.yaml":
        root = root.parent
    if not root.is_dir():
        return [Problem(root, "clip folder not found")]
    probs, cam_size = _check_clip_yaml(root / "clip.yaml")
    meta_probs, frames = _check_meta(root / "meta.csv")
    probs += meta_probs
    if not (root / "frames").is_dir():
        probs.append(Problem(root / "frames", "frames/ folder missing"))
    else:
        probs += _check_frames(root, root / "meta.csv", frames, cam_size)
    probs += _check_truth(root / "truth.yaml")
    return probs


def clip_summary(path: str | Path) -> list[str]:
    """Summary lines for a clip that passed the check."""
    from skysense.formats.clip import read_clip

    clip = read_clip(Path(path).parent if Path(path).name == "clip.yaml" else path)
    ts = [r["t"] for r in clip.meta if math.isfinite(r.get("t", math.nan))]
    dur = (ts[-1] - ts[0]) if len(ts) > 1 else 0.0
    cam = clip.info.camera
    return [
        f"clip: {len(clip)} frames over {dur:.1f} s at {clip.info.fps:g} fps, "
        f"{cam.width}x{cam.height}",
        f"masks: {'yes' if clip.has_masks else 'no'}; truth volumes: "
        f"{len(clip.truth) if clip.truth is not None else 'none'}",
    ]
