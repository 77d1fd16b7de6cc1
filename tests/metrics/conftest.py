"""Synthetic ground truth and predictions for the metric tests (random ellipses with noise)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from skysense.formats.segmentation import Segmentation
from skysense.metrics import masks_to_boxes


@dataclass
class GT:
    """A Sample-like ground truth: what the evaluator reads."""

    masks: np.ndarray
    classes: np.ndarray
    image: np.ndarray | None = None


def ellipse_mask(shape: tuple[int, int], center: tuple[float, float], axes: tuple[float, float],
                 angle: float) -> np.ndarray:
    """A filled ellipse as an (H, W) bool mask."""
    m = np.zeros(shape, np.uint8)
    c = (round(center[0]), round(center[1]))
    a = (max(1, round(axes[0])), max(1, round(axes[1])))
    cv2.ellipse(m, c, a, float(angle), 0, 360, 1, -1)
    return m.astype(bool)


def make_scene(rng: np.random.Generator, n_images: int = 16, shape: tuple[int, int] = (96, 128),
               n_classes: int = 2) -> tuple[list[GT], list[Segmentation]]:
    """Ground truth and noisy predictions: detections of most objects with scores that follow
    their quality, some wrong classes, duplicates, misses, false positives, background images
    and one image without any prediction."""
    h, w = shape
    gts, preds = [], []
    for i in range(n_images):
        n_obj = 0 if i == 0 else int(rng.integers(2, 9))
        masks, classes = [], []
        for _ in range(n_obj):
            c = (rng.uniform(10, w - 10), rng.uniform(10, h - 10))
            ax = (rng.uniform(5, 22), rng.uniform(5, 18))
            masks.append(ellipse_mask(shape, c, ax, rng.uniform(0, 180)))
            classes.append(int(rng.integers(0, n_classes)))
            if not masks[-1].any():
                masks[-1] = ellipse_mask(shape, (w / 2, h / 2), (5, 5), 0)
        gt_masks = np.array(masks, bool).reshape(-1, h, w)
        gts.append(GT(gt_masks, np.array(classes, int), np.zeros((h, w, 3), np.uint8)))
        if i == 1:  # an image with ground truth and no prediction at all
            preds.append(Segmentation.empty(h, w))
            continue
        p_masks, p_scores, p_classes = [], [], []
        for k, gm in enumerate(gt_masks):
            if rng.random() < 0.15:  # a miss
                continue
            ys, xs = np.nonzero(gm)
            c = (xs.mean() + rng.normal(0, 1.2), ys.mean() + rng.normal(0, 1.2))
            half = ((xs.max() - xs.min()) / 2, (ys.max() - ys.min()) / 2)
            ax = (half[0] * rng.normal(1, 0.08), half[1] * rng.normal(1, 0.08))
            pm = ellipse_mask(shape, c, ax, rng.uniform(0, 30) if rng.random() < 0.3 else 0)
            quality = (pm & gm).sum() / max((pm | gm).sum(), 1)
            p_masks.append(pm)
            p_scores.append(float(np.clip(0.2 + 0.7 * quality + rng.normal(0, 0.15), 0.002, 0.999)))
            wrong = rng.random() < 0.05
            p_classes.append(int((classes[k] + 1) % n_classes) if wrong else classes[k])
            if rng.random() < 0.15:  # a duplicate, shifted, usually lower
                p_masks.append(np.roll(pm, int(rng.integers(2, 6)), axis=1))
                p_scores.append(float(rng.uniform(0.002, 0.6)))
                p_classes.append(classes[k])
        for _ in range(int(rng.integers(0, 4))):  # false positives
            c = (rng.uniform(0, w), rng.uniform(0, h))
            ax = (rng.uniform(3, 15), rng.uniform(3, 15))
            pm = ellipse_mask(shape, c, ax, rng.uniform(0, 180))
            p_masks.append(pm)
            p_scores.append(float(rng.uniform(0.002, 0.8)))
            p_classes.append(int(rng.integers(0, n_classes)))
        pm = np.array(p_masks, bool).reshape(-1, h, w)
        keep = pm.reshape(len(pm), h * w).any(1)
        pm = pm[keep]
        boxes = masks_to_boxes(pm) + rng.normal(0, 1.0, (len(pm), 4))  # not exactly the masks'
        scores, classes_p = np.array(p_scores)[keep], np.array(p_classes, int)[keep]
        preds.append(Segmentation(boxes, scores, classes_p, pm))
    return gts, preds


@pytest.fixture
def scene() -> tuple[list[GT], list[Segmentation]]:
    """A fixed synthetic scene (seed 7)."""
    return make_scene(np.random.default_rng(7))


@pytest.fixture
def scene_factory():
    """The scene generator itself, for tests that want other seeds or sizes."""
    return make_scene
