"""The toy dataset maker: exact masks that agree with the labels, reproducible by seed."""

from __future__ import annotations

import cv2
import numpy as np

from skysense.datasets.polygons import denormalize_polygon, polygons_to_mask
from skysense.datasets.toy import make_toy_dataset, make_toy_sample


def test_toy_masks_agree_with_labels_and_instances_do_not_touch(tmp_path):
    root = make_toy_dataset(tmp_path / "toy", 4, 2, size=(96, 64), channels=3, seed=3)
    for label in sorted((root / "train" / "labels").glob("*.txt")):
        mask = cv2.imread(str(root / "train" / "masks" / f"{label.stem}.png"), cv2.IMREAD_UNCHANGED)
        polys = []
        for line in label.read_text().splitlines():
            vals = np.array(line.split()[1:], float).reshape(-1, 2)
            polys.append(denormalize_polygon(vals, 96, 64))
        filled = polygons_to_mask(polys, 64, 96)
        assert np.array_equal(filled, mask > 0)
        n_components = cv2.connectedComponents((mask > 0).astype(np.uint8), connectivity=8)[0] - 1
        assert n_components == len(polys) >= 1


def test_toy_sample_is_seeded_and_grayscale_works():
    a = make_toy_sample(np.random.default_rng(5), (80, 60), channels=1)
    b = make_toy_sample(np.random.default_rng(5), (80, 60), channels=1)
    assert a[0].shape == (60, 80) and a[0].dtype == np.uint8
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[2], b[2])
    # blobs are brighter than the sky around them
    assert a[0][a[2].any(0)].mean() > a[0][~a[2].any(0)].mean() + 40
