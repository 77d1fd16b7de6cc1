"""Writers for the MLAD-C / Ultralytics layout, shared by ``sim`` and the dataset tools."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import yaml

from skysense.core.errors import DataError
from skysense.core.files import staged_folder, write_text_atomic
from skysense.datasets.polygons import normalize_polygon

SPLITS = ("train", "val")
#: the value ignored pixels get in masks skysense writes (with ``ignore_value: 128``).
IGNORE_OUT = 128


def label_lines(
    classes: Sequence[int], polygons_px: Sequence[np.ndarray], width: int, height: int
) -> list[str]:
    """YOLO segmentation label lines ``class x1 y1 x2 y2 ...`` (normalised, 6 decimals)."""
    lines = []
    for cls, poly in zip(classes, polygons_px, strict=True):
        norm = normalize_polygon(poly, width, height)
        coords = " ".join(f"{v:.6f}" for v in norm.ravel())
        lines.append(f"{int(cls)} {coords}")
    return lines


def binary_mask_image(mask: np.ndarray, ignore: np.ndarray | None = None) -> np.ndarray:
    """A mask as the 8-bit 0/255 image the layout stores (nonzero input = cloud).

    With ``ignore`` ((H, W) bool), those pixels become ``IGNORE_OUT`` (write
    ``ignore_value: IGNORE_OUT`` in the dataset yaml beside it).
    """
    out = ((np.asarray(mask) != 0) * 255).astype(np.uint8)
    if ignore is not None:
        out[np.asarray(ignore, bool)] = IGNORE_OUT
    return out


def write_label_file(path: Path, lines: Sequence[str]) -> None:
    """Write a YOLO label file (one polygon per line; an empty file means no instance)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + ("\n" if lines else ""), encoding="utf-8")


@contextmanager
def staged_output(out: str | Path) -> Iterator[Path]:
    """Build a dataset in a hidden sibling folder and move it to ``out`` only when complete.

    A reader never sees a half-written dataset, and an error (or Ctrl-C) leaves nothing
    behind: the staging folder is removed and ``out`` is untouched (``core.files``).

    Raises:
        DataError: ``out`` exists already (nothing is overwritten).
    """
    out = Path(out)
    if out.exists():
        raise DataError("exists already; choose another --out or remove it first", out)
    with staged_folder(out, "dataset.yaml", "dataset") as tmp:
        yield tmp


def write_image(path: Path, image: np.ndarray) -> None:
    """Write an 8-bit image (H, W) or (H, W, 3) BGR; PNG is lossless, JPEG quality 95."""
    path.parent.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, 95] if path.suffix.lower() in (".jpg", ".jpeg") else [
        cv2.IMWRITE_PNG_COMPRESSION, 1]
    ok, buf = cv2.imencode(path.suffix, image, params)
    if not ok:
        raise DataError("cannot encode image", path)
    # not cv2.imwrite: it says only False where a full disk or a refused write has an errno
    path.write_bytes(buf.tobytes())


def write_sample(
    split_dir: Path,
    stem: str,
    image: np.ndarray,
    classes: Sequence[int],
    polygons_px: Sequence[np.ndarray],
    mask: np.ndarray,
    image_suffix: str = ".png",
) -> None:
    """Write one sample: ``images/STEM``, ``labels/STEM.txt`` and ``masks/STEM.png`` (0/255).

    Args:
        split_dir: the split folder (``ROOT/train``).
        stem: the file stem shared by the three files.
        image: (H, W) or (H, W, 3) uint8, BGR.
        classes: one class id per polygon.
        polygons_px: (K, 2) polygons in pixel coordinates.
        mask: (H, W) cloud mask, nonzero = cloud.
    """
    h, w = image.shape[:2]
    write_image(split_dir / "images" / f"{stem}{image_suffix}", image)
    lines = label_lines(classes, polygons_px, w, h)
    write_label_file(split_dir / "labels" / f"{stem}.txt", lines)
    write_image(split_dir / "masks" / f"{stem}.png", binary_mask_image(mask))


def write_dataset_yaml(
    root: Path,
    names: Sequence[str],
    filename: str = "dataset.yaml",
    channels: int = 3,
    *,
    cloud_value: int | None = None,
    ignore_value: int | None = None,
) -> Path:
    """Write the Ultralytics dataset yaml (``train``, ``val``, ``names``, ``channels``, and
    ``cloud_value`` / ``ignore_value`` where given; Ultralytics ignores those two).

    No ``path``: Ultralytics then takes the yaml's own folder as the root (skysense does too),
    so the dataset trains from any working directory and can be moved as a whole. (``path: .``
    would be resolved against the working directory by Ultralytics.)
    """
    data = {
        "train": "train/images",
        "val": "val/images",
        "names": {i: n for i, n in enumerate(names)},
        "channels": int(channels),
    }
    for key, v in (("cloud_value", cloud_value), ("ignore_value", ignore_value)):
        if v is not None:
            data[key] = int(v)
    p = Path(root) / filename
    write_text_atomic(p, yaml.safe_dump(data, sort_keys=False))
    return p
