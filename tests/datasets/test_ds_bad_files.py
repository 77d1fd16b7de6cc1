"""Bad image and mask files: each gets a documented handling or one clear error naming it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.core.errors import DataError
from skysense.datasets import check_dataset, open_dataset, read_image, read_mask


def _png(path, array):
    assert cv2.imwrite(str(path), array)
    return path


def test_zero_byte_and_corrupt_and_truncated_files_are_clear_errors(tmp_path):
    empty = tmp_path / "empty.png"
    empty.touch()
    with pytest.raises(DataError, match=r"empty\.png: empty file"):
        read_image(empty)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4 + b"IEND\xaeB`\x82")
    with pytest.raises(DataError, match=r"junk\.png: cannot decode"):
        read_image(junk)
    good = _png(tmp_path / "good.png", np.full((40, 50, 3), 120, np.uint8))
    cut = tmp_path / "cut.png"
    cut.write_bytes(good.read_bytes()[:-30])
    with pytest.raises(DataError, match="truncated PNG"):
        read_image(cut)
    ok, jpg = cv2.imencode(".jpg", np.random.default_rng(0).integers(0, 255, (64, 64, 3), np.uint8))
    assert ok
    (tmp_path / "cut.jpg").write_bytes(jpg.tobytes()[: len(jpg) // 2])
    with pytest.raises(DataError, match="truncated JPEG"):
        read_image(tmp_path / "cut.jpg")  # OpenCV alone would return a grey-filled image
    with pytest.raises(DataError, match="empty file"):
        read_mask(empty)


def test_alpha_channel_is_dropped(tmp_path):
    bgra = np.zeros((30, 40, 4), np.uint8)
    bgra[..., 0], bgra[..., 1], bgra[..., 2], bgra[..., 3] = 10, 20, 30, 0  # fully transparent
    img = read_image(_png(tmp_path / "a.png", bgra))
    assert img.shape == (30, 40, 3) and (img[0, 0] == [10, 20, 30]).all()
    # an RGBA mask with an opaque alpha: the alpha must not make every pixel cloud
    m = np.zeros((30, 40, 4), np.uint8)
    m[..., 3] = 255
    m[5:10, 5:10, :3] = 255
    mask = read_mask(_png(tmp_path / "m.png", m))
    assert mask.sum() == 25


def test_16_bit_image_is_refused_16_bit_mask_is_nonzero_cloud(tmp_path):
    with pytest.raises(DataError, match=r"16-bit image.*8 bits"):
        read_image(_png(tmp_path / "ir16.png", np.full((20, 20), 4000, np.uint16)))
    m = np.zeros((20, 20), np.uint16)
    m[2:6, 3:9] = 1000
    assert read_mask(_png(tmp_path / "m16.png", m)).sum() == 24


def test_zero_one_mask_reads_like_zero_255(tmp_path):
    m = np.zeros((20, 30), np.uint8)
    m[4:12, 5:20] = 1
    a = read_mask(_png(tmp_path / "m01.png", m))
    b = read_mask(_png(tmp_path / "m255.png", m * 255))
    assert a.dtype == bool and np.array_equal(a, b) and a.sum() == 8 * 15


def test_zero_one_masks_give_instances_and_bad_files_fail_loudly(toy):
    mdir = toy / "val" / "masks"
    first = sorted(mdir.iterdir())[0]
    ref = open_dataset(toy, "val")[0]
    m = cv2.imread(str(first), cv2.IMREAD_GRAYSCALE)
    _png(first, (m > 0).astype(np.uint8))  # 0/1
    for f in (toy / "val" / "labels").iterdir():
        f.unlink()
    (toy / "val" / "labels").rmdir()
    got = open_dataset(toy, "val")[0]
    assert np.array_equal(got.cloud_mask, ref.cloud_mask) and len(got.masks) == len(ref.masks)
    img = sorted((toy / "val" / "images").iterdir())[1]
    img.write_bytes(b"")
    with pytest.raises(DataError, match=f"{img.name}: empty file"):
        open_dataset(toy, "val")[1]
    assert any(p.file == img and "empty file" in p.message for p in check_dataset(toy))


def test_non_utf8_label_and_yaml_are_clear_errors(toy):
    from skysense.datasets.dsyaml import read_dataset_yaml
    from skysense.datasets.labels import read_label_file

    lab = sorted((toy / "train" / "labels").iterdir())[0]
    lab.write_bytes(b"0 0.1 0.1 0.2 0.1 0.2 0.2\n\xff\xfe junk\n")
    with pytest.raises(DataError, match=f"{lab.name}: not a UTF-8 text file"):
        read_label_file(lab)
    assert any(p.file == lab and "UTF-8" in p.message for p in check_dataset(toy))
    (toy / "dataset.yaml").write_bytes(b"names: [\xff]\n")
    with pytest.raises(DataError, match=r"dataset\.yaml: not a UTF-8"):
        read_dataset_yaml(toy / "dataset.yaml")
