"""Cross-check of mAP50 and mAP50-95 against pycocotools' COCOeval on the same predictions.

Our default AP is Ultralytics' integration (what ``yolo val`` and the paper report); COCOeval
integrates the same precision envelope as a step function. ``skysense.metrics.ap`` explains the
difference; here the pycocotools-style integration must agree with COCOeval to 1e-6 (same
matching, same envelope), and the reported Ultralytics figures within 0.01.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from skysense.metrics import SegmentationEvaluator, masks_to_boxes


def _rle(m: np.ndarray) -> dict:
    return mask_utils.encode(np.asfortranarray(m.astype(np.uint8))[:, :, None])[0]


def _xywh(b: np.ndarray) -> list[float]:
    return [float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])]


def coco_map(gts, preds, iou_type: str, n_classes: int = 2) -> tuple[float, float]:
    """(mAP50, mAP50-95) from pycocotools: COCO objects built in memory, maxDets raised to 300."""
    images, anns, dets = [], [], []
    for img_id, (gt, pred) in enumerate(zip(gts, preds, strict=True), start=1):
        h, w = gt.masks.shape[1:]
        images.append({"id": img_id, "height": h, "width": w})
        boxes = masks_to_boxes(gt.masks)
        for m, c, b in zip(gt.masks, gt.classes, boxes, strict=True):
            anns.append({"id": len(anns) + 1, "image_id": img_id, "category_id": int(c),
                         "segmentation": _rle(m), "area": float(m.sum()), "bbox": _xywh(b),
                         "iscrowd": 0})
        for m, s, c, b in zip(pred.masks, pred.scores, pred.classes, pred.boxes, strict=True):
            det = {"image_id": img_id, "category_id": int(c), "score": float(s)}
            if iou_type == "segm":
                det["segmentation"] = _rle(m)
            else:
                det["bbox"] = _xywh(b)
            dets.append(det)
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO()
        coco_gt.dataset = {"images": images, "annotations": anns,
                           "categories": [{"id": i, "name": str(i)} for i in range(n_classes)]}
        coco_gt.createIndex()
        coco_dt = coco_gt.loadRes(dets)
        ev = COCOeval(coco_gt, coco_dt, iou_type)
        ev.params.maxDets = [1, 10, 300]
        ev.evaluate()
        ev.accumulate()
    prec = ev.eval["precision"][:, :, :, 0, -1]  # (T, R, K) at area "all", maxDets 300
    valid = prec[0, 0] > -1  # categories with ground truth
    return float(prec[0][:, valid].mean()), float(prec[:, :, valid].mean())


def _evaluate(gts, preds) -> dict:
    ev = SegmentationEvaluator()
    for gt, pred in zip(gts, preds, strict=True):
        ev.process(gt, pred)
    return ev.evaluate()


@pytest.mark.parametrize("seed", [7, 11, 23])
def test_masks_agree_with_cocoeval_segm(scene_factory, seed: int) -> None:
    gts, preds = scene_factory(np.random.default_rng(seed))
    ours = _evaluate(gts, preds)
    ref50, ref = coco_map(gts, preds, "segm")
    assert ours["instances"] > 40 and 0.2 < ref < 0.9  # a scene where the metric is informative
    assert ours["coco_mAP50"] == pytest.approx(ref50, abs=1e-6)
    assert ours["coco_mAP50_95"] == pytest.approx(ref, abs=1e-6)
    assert abs(ours["mAP50"] - ref50) <= 0.01
    assert abs(ours["mAP50_95"] - ref) <= 0.01


@pytest.mark.parametrize("seed", [7, 11])
def test_boxes_agree_with_cocoeval_bbox(scene_factory, seed: int) -> None:
    gts, preds = scene_factory(np.random.default_rng(seed))
    ours = _evaluate(gts, preds)
    ref50, ref = coco_map(gts, preds, "bbox")
    assert ours["box_coco_mAP50"] == pytest.approx(ref50, abs=1e-6)
    assert ours["box_coco_mAP50_95"] == pytest.approx(ref, abs=1e-6)
    assert abs(ours["box_mAP50"] - ref50) <= 0.01
    assert abs(ours["box_mAP50_95"] - ref) <= 0.01
    assert ours["box_mAP50_95"] != pytest.approx(ours["mAP50_95"], abs=1e-3)  # boxes really differ


def test_crosscheck_is_sensitive(scene_factory) -> None:
    """Dropping the best detection of each image must move both figures the same way."""
    gts, preds = scene_factory(np.random.default_rng(7))
    from skysense.formats.segmentation import Segmentation

    cut = []
    for p in preds:
        keep = np.argsort(-p.scores)[1:]
        cut.append(Segmentation(p.boxes[keep], p.scores[keep], p.classes[keep], p.masks[keep]))
    full, worse = _evaluate(gts, preds), _evaluate(gts, cut)
    ref_full, ref_worse = coco_map(gts, preds, "segm")[1], coco_map(gts, cut, "segm")[1]
    assert worse["mAP50_95"] < full["mAP50_95"] - 0.02
    assert ref_worse < ref_full - 0.02
    assert worse["coco_mAP50_95"] == pytest.approx(ref_worse, abs=1e-6)
