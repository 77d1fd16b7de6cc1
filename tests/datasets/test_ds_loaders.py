"""Loaders for every layout (MLAD-C yaml, split folders, pair folders), colour and grayscale."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from skysense.core.errors import DataError
from skysense.datasets import open_dataset, read_image


def _as_mladc(toy: Path) -> Path:
    """Rename the toy yaml to mladc.yaml with an absolute path from another machine."""
    data = yaml.safe_load((toy / "dataset.yaml").read_text())
    data["path"] = "/home/someone/datasets/augmented_mladc"
    (toy / "mladc.yaml").write_text(yaml.safe_dump(data))
    (toy / "dataset.yaml").unlink()
    return toy / "mladc.yaml"


@pytest.mark.parametrize("fixture", ["toy", "toy_gray"])
def test_yaml_layout_reads_splits_with_exact_masks(fixture, request):
    root = request.getfixturevalue(fixture)
    train, val, both = (open_dataset(root, s) for s in ("train", "val", "all"))
    assert (len(train), len(val), len(both)) == (6, 3, 9)
    assert train.names == ["cloud"]
    assert train.channels == (1 if fixture == "toy_gray" else 3)
    for s in train:
        mask_file = cv2.imread(
            str(root / "train" / "masks" / f"{s.path.stem}.png"), cv2.IMREAD_UNCHANGED
        )
        assert s.image.ndim == (2 if fixture == "toy_gray" else 3)
        assert s.masks.shape == (len(s.polygons), s.height, s.width) and len(s.classes) == len(
            s.polygons
        )
        assert np.array_equal(s.cloud_mask, mask_file > 0)  # label fill == the stored mask


def test_mladc_yaml_with_foreign_absolute_path_reads_unchanged(toy):
    y = _as_mladc(toy)
    ds = open_dataset(y, "val")
    assert len(ds) == 3 and ds.layout.notes and "does not exist" in ds.layout.notes[0]
    assert len(open_dataset(toy, "train")) == 6  # the folder finds mladc.yaml too


def test_masks_only_gives_the_same_instances_as_labels(toy_gray):
    from_labels = list(open_dataset(toy_gray, "train"))
    shutil.rmtree(toy_gray / "train" / "labels")
    from_masks = list(open_dataset(toy_gray, "train"))
    for a, b in zip(from_labels, from_masks, strict=True):
        assert len(a.masks) == len(b.masks) >= 1
        for m in a.masks:  # every label instance is one mask component, exactly
            assert max(iou(m, n) for n in b.masks) == 1.0
        assert all(len(p) >= 3 for p in b.polygons)


def test_labels_only_fills_masks(toy):
    ref = [s.cloud_mask for s in open_dataset(toy, "val")]
    shutil.rmtree(toy / "val" / "masks")
    got = [s.cloud_mask for s in open_dataset(toy, "val")]
    assert all(np.array_equal(a, b) for a, b in zip(ref, got, strict=True))


@pytest.mark.parametrize("fixture", ["toy", "toy_gray"])
def test_pair_folder_splits_70_30_deterministically(fixture, request, tmp_path):
    root = request.getfixturevalue(fixture)
    pairs = tmp_path / "full_hd_mladc"
    for sub in ("images", "masks"):
        (pairs / sub).mkdir(parents=True)
        for split in ("train", "val"):
            for f in (root / split / sub).iterdir():
                shutil.copy(f, pairs / sub / f.name)
    tr, va = open_dataset(pairs, "train", seed=3), open_dataset(pairs, "val", seed=3)
    assert (len(tr), len(va)) == (6, 3)  # round(9 * 0.3) = 3
    assert set(tr.image_paths).isdisjoint(va.image_paths)
    assert set(tr.image_paths) | set(va.image_paths) == set(open_dataset(pairs, "all").image_paths)
    assert open_dataset(pairs, "val", seed=3).image_paths == va.image_paths
    other = [open_dataset(pairs, "val", seed=s).image_paths for s in range(6)]
    assert any(o != va.image_paths for o in other)  # the seed matters
    assert tr.channels == (1 if fixture == "toy_gray" else 3)
    s = va[0]
    assert s.mask_path is not None and s.label_path is None and len(s.masks) >= 1


def test_split_folders_without_yaml(toy):
    (toy / "dataset.yaml").unlink()
    ds = open_dataset(toy, "train")
    assert len(ds) == 6 and ds.names == ["cloud"] and ds.layout.kind == "splits"


def test_txt_image_lists_in_the_yaml(toy):
    files = sorted((toy / "train" / "images").iterdir())
    (toy / "train.txt").write_text("\n".join(f"./train/images/{f.name}" for f in files[:4]) + "\n")
    data = yaml.safe_load((toy / "dataset.yaml").read_text())
    data["train"] = "train.txt"
    (toy / "dataset.yaml").write_text(yaml.safe_dump(data))
    ds = open_dataset(toy, "train")
    assert len(ds) == 4 and all(s.label_path is not None for s in ds)


def test_channels_key_converts_every_image(toy):
    data = yaml.safe_load((toy / "dataset.yaml").read_text())
    data["channels"] = 1
    (toy / "dataset.yaml").write_text(yaml.safe_dump(data))
    ds = open_dataset(toy, "val")
    assert ds.channels == 1 and ds[0].image.ndim == 2
    assert np.array_equal(ds[0].image, read_image(ds.image_paths[0], 1))


def test_open_reads_no_image(tmp_path):
    """A 5,488-image dataset of zero-byte files opens: listing only, no image is decoded."""
    root = tmp_path / "big"
    for split, n in (("train", 4000), ("val", 1488)):
        for sub, ext in (("images", ".jpg"), ("labels", ".txt")):
            d = root / split / sub
            d.mkdir(parents=True)
            for i in range(n):
                (d / f"{split}{i:05d}{ext}").touch()
    (root / "mladc.yaml").write_text(
        "path: .\ntrain: train/images\nval: val/images\nnames: {0: cloud}\nchannels: 3\n"
    )
    ds = open_dataset(root, "all")
    assert len(ds) == 5488 and ds.channels == 3
    with pytest.raises(DataError, match="empty file"):
        ds[0]


def test_bad_paths_and_splits_are_clear_errors(tmp_path, toy):
    with pytest.raises(DataError, match="not found"):
        open_dataset(tmp_path / "nope")
    with pytest.raises(DataError, match="split must be one of"):
        open_dataset(toy, "test-set")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no dataset here"):
        open_dataset(tmp_path / "empty")


def test_slicing_and_negative_index(toy):
    ds = open_dataset(toy, "train")
    assert len(ds[1:3]) == 2 and ds[-1].path == ds.image_paths[-1]


def iou(a, b) -> float:
    """Intersection over union of two boolean masks (1 when both are empty)."""
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0
