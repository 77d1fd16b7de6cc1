"""Conversion (yolo, masks, COCO) and splitting: round trips keep every instance."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil

import numpy as np
import pytest

from skysense.core.errors import DataError
from skysense.datasets import convert_dataset, open_dataset, split_dataset
from skysense.datasets.polygons import polygons_to_mask


def iou(a, b) -> float:
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0


def _best_ious(ref, got):
    """For each reference instance, its best IoU among the other sample's instances."""
    return [max((iou(m, n) for n in got.masks), default=0.0) for m in ref.masks]


@pytest.mark.parametrize("fixture", ["toy", "toy_gray"])
def test_yolo_to_masks_to_yolo_keeps_every_instance(fixture, request, tmp_path):
    root = request.getfixturevalue(fixture)
    masks = convert_dataset(root, tmp_path / "m", "masks")
    assert not (masks / "train" / "labels").exists() and (masks / "dataset.yaml").is_file()
    yolo = convert_dataset(masks, tmp_path / "y", "yolo")
    assert not (yolo / "train" / "masks").exists()
    for split in ("train", "val"):
        ref, got = open_dataset(root, split), open_dataset(yolo, split)
        assert len(ref) == len(got) and got.channels == ref.channels
        for a, b in zip(ref, got, strict=True):
            assert len(a.masks) == len(b.masks)
            assert min(_best_ious(a, b)) >= 0.99  # after contour tracing + Douglas–Peucker (1 px)
            assert b.path.read_bytes() == a.path.read_bytes()  # images copied byte for byte


def test_coco_export_scores_map_1_against_itself(toy, tmp_path):
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    out = convert_dataset(toy, tmp_path / "coco", "coco")
    ann = out / "annotations" / "instances_val.json"
    data = json.loads(ann.read_text())
    ds = open_dataset(toy, "val")
    assert len(data["images"]) == 3 and len(data["annotations"]) == sum(len(s.masks) for s in ds)
    assert data["categories"] == [{"id": 1, "name": "cloud", "supercategory": "cloud"}]
    assert all((out / "val" / "images" / im["file_name"]).is_file() for im in data["images"])
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(ann))
        dets = [
            {
                "image_id": a["image_id"],
                "category_id": a["category_id"],
                "segmentation": a["segmentation"],
                "score": 1.0,
            }
            for a in data["annotations"]
        ]
        ev = COCOeval(gt, gt.loadRes(dets), "segm")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0) and ev.stats[1] == pytest.approx(1.0)
    # the RLE decodes to the loader's masks
    from pycocotools import mask as mask_utils

    first = [a for a in data["annotations"] if a["image_id"] == 1]
    decoded = [mask_utils.decode(a["segmentation"]).astype(bool) for a in first]
    assert all(np.array_equal(d, m) for d, m in zip(decoded, ds[0].masks, strict=True))


def test_convert_refuses_existing_out_and_leaves_nothing_on_error(toy, tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(DataError, match="exists already"):
        convert_dataset(toy, tmp_path / "taken", "yolo")
    with pytest.raises(DataError, match="--to must be"):
        convert_dataset(toy, tmp_path / "x", "voc")
    bad = sorted((toy / "val" / "labels").iterdir())[-1]
    bad.write_text("0 0.1 0.2 0.3\n")
    with pytest.raises(DataError, match=f"{bad.name}:1: odd number"):
        convert_dataset(toy, tmp_path / "half", "masks")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken", "toy"]  # no partial output


def test_split_is_deterministic_and_matches_on_the_fly_split(toy, tmp_path):
    pairs = tmp_path / "pairs"
    for sub in ("images", "masks"):
        (pairs / sub).mkdir(parents=True)
        for split in ("train", "val"):
            for f in (toy / split / sub).iterdir():
                shutil.copy(f, pairs / sub / f.name)
    a = split_dataset(pairs, tmp_path / "a", val_frac=0.3, seed=5)
    b = split_dataset(pairs, tmp_path / "b", val_frac=0.3, seed=5, link=True)
    names = lambda root, s: sorted(p.name for p in (root / s / "images").iterdir())  # noqa: E731
    assert names(a, "val") == names(b, "val") and len(names(a, "val")) == 3
    assert names(a, "val") == sorted(p.name for p in open_dataset(pairs, "val", seed=5).image_paths)
    assert os.path.islink(next((b / "val" / "images").iterdir()))
    assert len(open_dataset(a, "train")) == 6 and (a / "train" / "masks").is_dir()
    c = split_dataset(toy, tmp_path / "c", val_frac=0.5, seed=1)  # pools train + val
    assert len(open_dataset(c, "all")) == 9 and len(open_dataset(c, "val")) == 4  # round(4.5) = 4
    with pytest.raises(DataError, match="val_frac"):
        split_dataset(pairs, tmp_path / "d", val_frac=1.5)
    assert not (tmp_path / "d").exists()


def test_masks_only_to_coco_uses_components(toy_gray, tmp_path):
    shutil.rmtree(toy_gray / "train" / "labels")
    shutil.rmtree(toy_gray / "val" / "labels")
    out = convert_dataset(toy_gray, tmp_path / "coco", "coco")
    data = json.loads((out / "annotations" / "instances_train.json").read_text())
    ds = open_dataset(toy_gray, "train")
    assert len(data["annotations"]) == sum(len(s.masks) for s in ds)
    for s in ds:  # traced polygons are lossless: each fills back to its component exactly
        for p, m in zip(s.polygons, s.masks, strict=True):
            assert np.array_equal(polygons_to_mask([p], s.height, s.width), m)
