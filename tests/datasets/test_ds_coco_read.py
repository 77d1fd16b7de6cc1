"""COCO instance JSON reads back as a dataset: ``data convert --to coco`` has a way back.

RLE (what skysense writes), uncompressed RLE and polygons all decode; categories map onto the
same class ids; the COCO folder passes ``data check`` and converts to masks again.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from skysense.cli import main
from skysense.datasets import convert_dataset, make_toy_dataset, open_dataset


def test_coco_round_trip_keeps_every_instance(tmp_path: Path, capsys) -> None:
    src = make_toy_dataset(tmp_path / "toy", 4, 2, size=(96, 72))
    coco_dir = convert_dataset(src, tmp_path / "coco", "coco")
    for split in ("train", "val"):
        a, b = open_dataset(src, split), open_dataset(coco_dir, split)
        assert len(a) == len(b) > 0
        assert b.layout.kind == "coco"
        for sa, sb in zip(a, b, strict=True):
            assert sa.path.name == sb.path.name
            np.testing.assert_array_equal(sa.cloud_mask, sb.cloud_mask)
            assert sorted(sa.classes.tolist()) == sorted(sb.classes.tolist())
            assert len(sb.polygons) == len(sb.masks)
    assert main(["data", "check", str(coco_dir)]) == 0, capsys.readouterr().out
    back = tmp_path / "back"
    assert main(["data", "convert", str(coco_dir), "--out", str(back), "--to", "masks"]) == 0
    assert len(open_dataset(back, "train")) == 4


def test_polygons_and_uncompressed_rle_in_cocos_own_layout(tmp_path: Path) -> None:
    root = tmp_path / "coco"
    (root / "train2017").mkdir(parents=True)
    (root / "annotations").mkdir()
    cv2.imwrite(str(root / "train2017" / "a.jpg"), np.full((40, 50, 3), 128, np.uint8))
    rle_mask = np.zeros((40, 50), np.uint8)
    rle_mask[5:15, 30:45] = 1
    counts, last, run = [], 0, 0
    for v in rle_mask.flatten(order="F"):  # COCO's column-major run lengths, from 0
        if v != last:
            counts.append(run)
            last, run = v, 0
        run += 1
    counts.append(run)
    data = {
        "images": [{"id": 7, "file_name": "a.jpg", "width": 50, "height": 40}],
        "categories": [{"id": 3, "name": "cumulus"}, {"id": 9, "name": "stratus"}],
        "annotations": [
            {"id": 1, "image_id": 7, "category_id": 9, "iscrowd": 0,
             "segmentation": [[10, 10, 30, 10, 30, 30, 10, 30]]},
            {"id": 2, "image_id": 7, "category_id": 3, "iscrowd": 1,
             "segmentation": {"size": [40, 50], "counts": counts}},
        ],
    }
    (root / "annotations" / "instances_train2017.json").write_text(json.dumps(data))
    ds = open_dataset(root, "train")
    assert list(ds.names) == ["cumulus", "stratus"]
    s = ds[0]
    assert s.classes.tolist() == [1, 0]
    assert abs(int(s.masks[0].sum()) - 400) <= 45  # the 20x20 polygon, rasterised
    np.testing.assert_array_equal(s.masks[1], rle_mask.astype(bool))


def test_broken_coco_references_are_named(tmp_path: Path, capsys) -> None:
    src = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 48))
    coco_dir = convert_dataset(src, tmp_path / "coco", "coco")
    ann = coco_dir / "annotations" / "instances_train.json"
    data = json.loads(ann.read_text())
    data["annotations"][0]["category_id"] = 99
    data["images"][1]["file_name"] = "missing.png"
    ann.write_text(json.dumps(data))
    assert main(["data", "check", str(coco_dir)]) == 1
    out = capsys.readouterr().err  # problems go to stderr
    assert "category_id 99 is not in categories" in out and "'missing.png'" in out, out
