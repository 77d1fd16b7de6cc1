"""Mask AP by COCO area range (pycocotools): the overall row is the COCO-style mAP, and a
segmenter that misses only the small clouds scores zero on small and full marks on large."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysense.core.errors import ShapeError
from skysense.formats.segmentation import Segmentation
from skysense.metrics import SegmentationEvaluator, SizeBreakdown, format_sizes, masks_to_boxes


def _evaluate_both(gts, preds) -> tuple[dict, dict]:
    ev, sizes = SegmentationEvaluator(max_det=100), SizeBreakdown(max_det=100)
    for gt, pred in zip(gts, preds, strict=True):
        ev.process(gt, pred)
        sizes.process(gt, pred)
    return ev.evaluate(), sizes.evaluate()


@pytest.mark.parametrize("seed", [7, 11])
def test_all_row_is_the_coco_style_map(scene_factory, seed: int) -> None:
    gts, preds = scene_factory(np.random.default_rng(seed))
    ours, sizes = _evaluate_both(gts, preds)
    assert sizes["all"]["instances"] == ours["instances"]
    assert sizes["all"]["mAP50"] == pytest.approx(ours["coco_mAP50"], abs=1e-6)
    assert sizes["all"]["mAP50_95"] == pytest.approx(ours["coco_mAP50_95"], abs=1e-6)
    parts = sum(sizes[k]["instances"] for k in ("small", "medium", "large"))
    assert parts == ours["instances"]


class _GT:
    def __init__(self, masks: np.ndarray) -> None:
        self.masks, self.classes = masks, np.zeros(len(masks), int)
        self.image = np.zeros((*masks.shape[1:], 3), np.uint8)


def _squares(shape, squares) -> np.ndarray:
    out = np.zeros((len(squares), *shape), bool)
    for i, (x, y, s) in enumerate(squares):
        out[i, y : y + s, x : x + s] = True
    return out


def test_missing_only_small_clouds_shows_in_small_alone() -> None:
    shape = (240, 320)
    gts, preds = [], []
    for k in range(4):
        masks = _squares(shape, [(10 + k, 10, 12), (200, 20 + k, 14), (40, 100, 110 + k)])
        gts.append(_GT(masks))
        found = masks[2:]  # the large square only, exactly
        preds.append(Segmentation(masks_to_boxes(found), np.array([0.9]), np.array([0]), found))
    sizes = SizeBreakdown(max_det=100)
    for gt, pred in zip(gts, preds, strict=True):
        sizes.process(gt, pred)
    out = sizes.evaluate()
    assert (out["small"]["instances"], out["medium"]["instances"]) == (8, 0)
    assert out["large"]["instances"] == 4
    assert out["small"]["mAP50"] == pytest.approx(0.0)
    assert out["large"]["mAP50"] == pytest.approx(1.0)
    assert math.isnan(out["medium"]["mAP50"])  # no ground truth in that range
    assert 0.0 < out["all"]["mAP50"] < 0.5
    table = format_sizes(out)
    assert "small (< 32² px)" in table and "large (> 96² px)" in table


def test_predictions_at_another_size_are_refused() -> None:
    gt = _GT(_squares((64, 64), [(5, 5, 10)]))
    small = np.zeros((1, 32, 32), bool)
    bad = Segmentation(np.zeros((1, 4)), np.array([0.5]), np.array([0]), small)
    with pytest.raises(ShapeError, match=r"pred\.masks"):
        SizeBreakdown().process(gt, bad)
