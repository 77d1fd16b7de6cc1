"""Converting between layouts (YOLO labels, binary masks) and to COCO instance JSON.

Every output is written into a hidden staging folder and moved to ``--out`` only when
complete; an existing ``--out`` is never overwritten. Outputs always have split folders
(``train/``, ``val/``, and ``test/`` where the source has one) and a ``dataset.yaml``: a pair
folder (``full_hd_mladc``) is split on the fly exactly as ``open_dataset`` splits it.
Images are copied byte for byte (no re-encoding).

Round trips: labels → masks fills the polygons; masks → labels traces each 8-connected
component (instances that touch in a binary mask merge: a binary mask cannot tell them
apart, so keep instances apart if they must survive a round trip through masks).
COCO export holds one RLE mask per instance (pycocotools ``mask.encode``), category ids
``class + 1`` (COCO reserves 0), and ``file_name`` relative to ``SPLIT/images``.

Mask values: the source's ``cloud_value`` / ``ignore_value`` (its yaml's, or passed for a
layout without yaml) decide what is cloud. ``--to masks`` keeps the ignored pixels, written
as ``IGNORE_OUT`` (128) with ``ignore_value: 128`` in the new dataset.yaml; YOLO labels and
COCO polygons cannot hold an ignore region, so those outputs lose it (its pixels are sky
there). A ``metadata.csv`` at the source's root is copied to the output's root.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.datasets.layout import Entry, Layout, resolve_layout, split_indices
from skysense.datasets.loader import load_sample, mask_values
from skysense.datasets.metadata import METADATA_NAME
from skysense.datasets.sample import Sample
from skysense.datasets.writers import (
    IGNORE_OUT,
    binary_mask_image,
    label_lines,
    staged_output,
    write_dataset_yaml,
    write_image,
    write_label_file,
)

TARGETS = ("yolo", "masks", "coco")


def split_entries(layout: Layout, val_frac: float = 0.3, seed: int = 0) -> dict[str, list[Entry]]:
    """The source's entries by output split (pair folders split as open_dataset does)."""
    if layout.unsplit:
        everything = layout.entries("all")
        is_val = split_indices(len(everything), val_frac, seed)
        return {
            "train": [e for e, v in zip(everything, is_val, strict=True) if not v],
            "val": [e for e, v in zip(everything, is_val, strict=True) if v],
        }
    out: dict[str, list[Entry]] = {}
    for e in layout.entries("all"):
        out.setdefault(e.split, []).append(e)
    return out


def _unique(entries: list[Entry], split: str) -> None:
    seen: dict[str, Path] = {}
    for e in entries:
        if e.stem in seen:
            raise DataError(f"duplicate stem '{e.stem}' in {split} (also {seen[e.stem]})", e.image)
        seen[e.stem] = e.image


def _dataset_channels(layout: Layout, entries: Iterable[Entry]) -> int:
    if layout.channels is not None:
        return layout.channels
    from skysense.formats.images import read_image

    first = next(iter(entries), None)
    return 3 if first is None or read_image(first.image).ndim == 3 else 1


def _coco_records(
    entry: Entry, sample: Sample, image_id: int, first_ann_id: int
) -> tuple[dict, list[dict]]:
    """The COCO image record and RLE annotations of one sample (encoded at once, so memory
    stays flat: only the compact RLE strings are kept)."""
    from pycocotools import mask as mask_utils

    h, w = sample.height, sample.width
    image = {"id": image_id, "file_name": entry.image.name, "width": w, "height": h}
    anns = []
    for m, cls in zip(sample.masks, sample.classes, strict=True):
        rle = mask_utils.encode(np.asfortranarray(m.astype(np.uint8)))
        area = float(mask_utils.area(rle))
        if area <= 0:
            continue
        bbox = [float(v) for v in mask_utils.toBbox(rle)]
        rle["counts"] = rle["counts"].decode("ascii")
        anns.append(
            {
                "id": first_ann_id + len(anns),
                "image_id": image_id,
                "category_id": int(cls) + 1,
                "segmentation": rle,
                "area": area,
                "bbox": bbox,
                "iscrowd": 0,
            }
        )
    return image, anns


def convert_dataset(
    src: str | Path,
    out: str | Path,
    to: str = "yolo",
    *,
    val_frac: float = 0.3,
    seed: int = 0,
    progress: Callable | None = None,
    cloud_value: int | None = None,
    ignore_value: int | None = None,
) -> Path:
    """Convert a dataset to another layout.

    Args:
        src: anything ``open_dataset`` accepts.
        out: the new dataset folder (must not exist).
        to: ``"yolo"`` (images + labels), ``"masks"`` (images + 0/255 masks) or ``"coco"``
            (``SPLIT/images`` + ``annotations/instances_SPLIT.json``).
        val_frac: the val fraction of a pair-folder source's split.
        seed: that split's seed.
        progress: optional ``progress(iterable, total=..., desc=...)`` wrapper.
        cloud_value: the source's cloud mask value, for a layout without yaml.
        ignore_value: the source's ignored mask value, likewise.

    Returns:
        ``out``.

    Raises:
        DataError: an unknown target, an unreadable source file, duplicate stems, ``out``
            exists, bad mask values. Nothing is left behind on error.
    """
    if to not in TARGETS:
        raise DataError(f"--to must be one of {', '.join(TARGETS)}, got {to!r}")
    layout = resolve_layout(src)
    cloud_value, ignore_value = mask_values(layout, cloud_value, ignore_value)
    splits = split_entries(layout, val_frac, seed)
    names = layout.names
    out = Path(out)
    with staged_output(out) as tmp:
        channels = _dataset_channels(layout, (e for v in splits.values() for e in v))
        for split, entries in splits.items():
            _unique(entries, split)
            items = (
                entries
                if progress is None
                else progress(entries, total=len(entries), desc=f"{to} {split}")
            )
            coco: dict = {
                "info": {"description": "exported by skysense data convert --to coco"},
                "images": [],
                "annotations": [],
                "categories": [
                    {"id": i + 1, "name": n, "supercategory": "cloud"} for i, n in enumerate(names)
                ],
            }
            for entry in items:
                sample = load_sample(entry, len(names), cloud_value=cloud_value,
                                     ignore_value=ignore_value)
                image_dst = tmp / split / "images" / entry.image.name
                image_dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(entry.image, image_dst)
                if to == "yolo":
                    lines = label_lines(
                        sample.classes, sample.polygons, sample.width, sample.height
                    )
                    write_label_file(tmp / split / "labels" / f"{entry.stem}.txt", lines)
                elif to == "masks":
                    write_image(
                        tmp / split / "masks" / f"{entry.stem}.png",
                        binary_mask_image(sample.cloud_mask, sample.ignore),
                    )
                else:
                    image, anns = _coco_records(
                        entry, sample, len(coco["images"]) + 1, len(coco["annotations"]) + 1
                    )
                    coco["images"].append(image)
                    coco["annotations"].extend(anns)
            if to == "coco":
                ann = tmp / "annotations" / f"instances_{split}.json"
                ann.parent.mkdir(parents=True, exist_ok=True)
                ann.write_text(json.dumps(coco), encoding="utf-8")
        if to != "coco":
            keep_ignore = to == "masks" and ignore_value is not None
            write_dataset_yaml(tmp, list(names), channels=channels,
                               ignore_value=IGNORE_OUT if keep_ignore else None)
        if (layout.root / METADATA_NAME).is_file():
            shutil.copyfile(layout.root / METADATA_NAME, tmp / METADATA_NAME)
    return out
