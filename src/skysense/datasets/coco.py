"""COCO instance JSON as a dataset layout: the way back from ``data convert --to coco``.

A folder with ``annotations/instances_SPLIT.json`` is read as a dataset. ``file_name`` is
looked up under ``SPLIT/images/`` (what skysense writes), ``SPLIT/``, ``images/`` and the
folder itself (COCO's own ``train2017/`` layouts too). Segmentations may be polygons, RLE
(compressed, as pycocotools writes it) or uncompressed RLE, decoded by pycocotools;
categories become class ids in the order of their COCO ids (skysense writes ``class + 1``,
so a round trip keeps the ids). Each annotation is one instance; its polygon for the YOLO
view is traced from its mask.
"""

from __future__ import annotations

import functools
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.core.limits import check_buffer, check_pixels
from skysense.core.problems import Problem

ANNOTATIONS_DIR = "annotations"
_PREFIX = "instances_"


@dataclass(frozen=True)
class CocoIndex:
    """One instances JSON, indexed: image records, annotations per image, class of each id."""

    file: Path
    split: str
    names: tuple[str, ...]
    class_of: dict[int, int]
    images: dict[int, dict]
    anns: dict[int, list[dict]]
    problems: tuple[Problem, ...] = field(default_factory=tuple)


def annotation_files(root: Path) -> list[Path]:
    """``annotations/instances_*.json`` under ``root``, sorted."""
    return sorted((root / ANNOTATIONS_DIR).glob(f"{_PREFIX}*.json"))


def split_of(ann_file: Path) -> str:
    """``instances_val2017.json`` -> ``val``: the skysense split a COCO file feeds."""
    name = ann_file.stem[len(_PREFIX):]
    for split in ("train", "val", "test"):
        if name.startswith(split):
            return split
    return name


def _check_ann(a: object, images: dict, class_of: dict) -> str | None:
    if not isinstance(a, dict):
        return "an annotation that is not a mapping"
    if a.get("image_id") not in images:
        return f"annotation {a.get('id')}: image_id {a.get('image_id')!r} is not in images"
    if a.get("category_id") not in class_of:
        return (f"annotation {a.get('id')}: category_id {a.get('category_id')!r} is not in "
                "categories")
    seg = a.get("segmentation")
    if not (isinstance(seg, list) or (isinstance(seg, dict) and "counts" in seg)):
        return f"annotation {a.get('id')}: segmentation must be polygons or RLE"
    return None


@functools.lru_cache(maxsize=8)
def _index(path: Path, mtime_ns: int) -> CocoIndex:
    try:
        data = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(f"not a readable COCO JSON: {exc}", path) from exc
    if not isinstance(data, dict) or not all(isinstance(data.get(k), list)
                                              for k in ("images", "annotations", "categories")):
        raise DataError("COCO instances JSON needs lists 'images', 'annotations', 'categories'",
                        path)
    cats = sorted((c for c in data["categories"] if isinstance(c, dict) and "id" in c),
                  key=lambda c: c["id"])
    class_of = {c["id"]: i for i, c in enumerate(cats)}
    names = tuple(str(c.get("name", c["id"])) for c in cats)
    images = {im["id"]: im for im in data["images"]
              if isinstance(im, dict) and {"id", "file_name", "width", "height"} <= set(im)}
    anns: dict[int, list[dict]] = {i: [] for i in images}
    problems = []
    for a in data["annotations"]:
        bad = _check_ann(a, images, class_of)
        if bad:
            problems.append(Problem(path, bad))
        else:
            anns[a["image_id"]].append(a)
    if len(images) != len(data["images"]):
        problems.append(Problem(path, "an image record lacks id, file_name, width or height"))
    return CocoIndex(path, split_of(path), names, class_of, images, anns, tuple(problems))


def read_index(path: Path) -> CocoIndex:
    """The parsed and indexed JSON (cached while the file is unchanged)."""
    path = Path(path)
    return _index(path, path.stat().st_mtime_ns)


def find_image(root: Path, split_name: str, file_name: str) -> Path | None:
    """Where an image record's ``file_name`` lies (see the module docstring)."""
    for base in (root / split_name / "images", root / split_name, root / "images", root):
        p = base / file_name
        if p.is_file() or p.is_symlink():
            return p
    return None


def instance_masks(index: CocoIndex, image_id: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, H, W) bool masks and (N,) class ids of one image's annotations.

    Raises:
        DataError: a segmentation pycocotools cannot decode (naming the JSON and annotation);
            an image record over ``SKYSENSE_MAX_PIXELS`` or masks over
            ``SKYSENSE_MAX_BUFFER_MB`` (``core.limits``), before anything is decoded.
    """
    from pycocotools import mask as mask_utils

    im = index.images[image_id]
    h, w = int(im["height"]), int(im["width"])
    n = len(index.anns.get(image_id, []))
    check_pixels(w, h, index.file, f"image {image_id}'s record:")
    check_buffer(n * h * w, f"image {image_id}'s {n} instance masks of {w}x{h}", index.file,
                 error=DataError)
    masks, classes = [], []
    for a in index.anns.get(image_id, []):
        seg = a["segmentation"]
        try:
            if isinstance(seg, list):
                rle = mask_utils.merge(mask_utils.frPyObjects(seg, h, w))
            elif isinstance(seg["counts"], list):
                rle = mask_utils.frPyObjects(seg, h, w)
            else:
                rle = dict(seg, counts=seg["counts"].encode("ascii"))
            with warnings.catch_warnings():  # pycocotools' numpy-2 copy= notice, harmless
                warnings.simplefilter("ignore", DeprecationWarning)
                m = mask_utils.decode(rle).astype(bool)
        except (TypeError, ValueError, KeyError, IndexError, UnicodeError) as exc:
            raise DataError(f"annotation {a.get('id')}: cannot decode its segmentation ({exc})",
                            index.file) from exc
        if m.shape != (h, w):
            raise DataError(f"annotation {a.get('id')}: mask is {m.shape[1]}x{m.shape[0]} but "
                            f"its image record says {w}x{h}", index.file)
        masks.append(m)
        classes.append(index.class_of[a["category_id"]])
    stack = np.stack(masks) if masks else np.zeros((0, h, w), bool)
    return stack, np.array(classes, dtype=np.int64)
