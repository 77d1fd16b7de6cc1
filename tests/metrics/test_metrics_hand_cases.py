"""Small cases whose metrics are derived by hand (derivations in the docstrings).

Notation: a PR point (r, p) per detection in descending confidence. Ultralytics pads the curve
with (0, 1) in front and (r_last, 0), (1, 0) behind, takes the envelope, interpolates linearly
at x = 0, 0.01, ..., 1 (np.interp picks the right-most of duplicate x values) and integrates with
the trapezoid rule, whose end points weigh 0.005 and inner points 0.01. COCO takes at each x
the envelope at the first point with recall >= x (0 past the last recall) and averages.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from skysense.core.errors import ShapeError
from skysense.formats.segmentation import Segmentation
from skysense.metrics import (
    SegmentationEvaluator,
    ap_coco,
    ap_per_class,
    ap_ultralytics,
    box_iou,
    mask_iou,
    masks_to_boxes,
    match_predictions,
    pixel_scores,
)

H, W = 40, 60


def rect(x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[y0:y1, x0:x1] = True
    return m


def gt(*masks: np.ndarray, classes: list[int] | None = None) -> SimpleNamespace:
    arr = np.array(masks, bool).reshape(-1, H, W)
    return SimpleNamespace(masks=arr, classes=np.array(classes or [0] * len(arr), int))


def pred(masks: list[np.ndarray], scores: list[float],
         classes: list[int] | None = None) -> Segmentation:
    arr = np.array(masks, bool).reshape(-1, H, W)
    cls = np.array(classes or [0] * len(arr), int)
    return Segmentation(masks_to_boxes(arr), np.array(scores, float), cls, arr)


def run(pairs) -> dict:
    ev = SegmentationEvaluator({0: "cloud", 1: "other"})
    for g, p in pairs:
        ev.process(g, p)
    return ev.evaluate()


A, B = rect(0, 0, 10, 10), rect(30, 20, 50, 35)


def test_perfect_predictions() -> None:
    """Every object found exactly, nothing else: COCO AP 1 at every threshold.

    Ultralytics: PR points (0.5, 1), (1, 1); padded x (0, .5, 1, 1, 1), envelope (1, 1, 1, 0, 0);
    at x = 1 np.interp takes the last duplicate, 0, so the trapezoid loses half of the last
    interval: 1 - 0.005 = 0.995, the well-known 0.995 of ``yolo val`` on perfect data.
    Precision and recall are 1, pixel metrics 1.
    """
    out = run([(gt(A, B), pred([A, B], [0.9, 0.8]))])
    assert out["coco_mAP50"] == pytest.approx(1.0) and out["coco_mAP50_95"] == pytest.approx(1.0)
    assert out["mAP50"] == pytest.approx(0.995) and out["mAP50_95"] == pytest.approx(0.995)
    assert out["box_mAP50_95"] == pytest.approx(0.995)
    assert out["precision"] == pytest.approx(1.0) and out["recall"] == pytest.approx(1.0)
    for k in ("pixel_precision", "pixel_recall", "pixel_iou", "pixel_f1"):
        assert out[k] == pytest.approx(1.0)
    assert out["images"] == 1 and out["instances"] == 2 and out["predictions"] == 2


def test_no_predictions() -> None:
    """No detection at all: no TP, so AP, P, R are 0; no predicted pixel: pixel P, R, IoU 0."""
    out = run([(gt(A, B), Segmentation.empty(H, W))])
    for k in ("mAP50", "mAP50_95", "coco_mAP50", "precision", "recall", "pixel_recall",
              "pixel_iou", "pixel_precision", "box_mAP50"):
        assert out[k] == 0.0, k


def test_fp_scored_above_tp() -> None:
    """One object; a false positive (score 0.9) ranks above the true positive (0.8).

    PR points (0, 0), (1, 0.5). COCO: envelope 0.5 everywhere up to recall 1 -> AP 0.5.
    Ultralytics: padded x (0, 0, 1, 1, 1), envelope (1, .5, .5, 0, 0): 0.5 at x = 0 (right-most
    duplicate) and inside, 0 at x = 1 -> 0.5 - 0.005 * 0.5 = 0.4975.
    """
    out = run([(gt(A), pred([B, A], [0.9, 0.8]))])
    assert out["coco_mAP50"] == pytest.approx(0.5)
    assert out["mAP50"] == pytest.approx(0.4975)
    assert out["mAP50_95"] == pytest.approx(0.4975)  # the TP is exact at every threshold


def test_tp_scored_above_fp() -> None:
    """The same two detections the other way round: PR (1, 1), (1, 0.5), the envelope is 1, so
    the FP ranked last costs nothing: COCO 1.0, Ultralytics 0.995 (as for perfect data)."""
    out = run([(gt(A), pred([A, B], [0.9, 0.8]))])
    assert out["coco_mAP50"] == pytest.approx(1.0)
    assert out["mAP50"] == pytest.approx(0.995)


def test_half_recall() -> None:
    """Two objects, one found exactly. COCO: x = 0 ... 0.5 reach recall 0.5 at precision 1,
    51 of 101 points -> 51/101 = 0.50495. Ultralytics: 1 for x < 0.5, 0 from x = 0.5 (the
    duplicate 0.5 takes the sentinel 0) -> 0.005 + 48 * 0.01 + 0.005 = 0.49 plus the half
    interval 0.49..0.5 falling 1 -> 0: 0.005, total 0.495. Recall at max F1 is 0.5."""
    out = run([(gt(A, B), pred([A], [0.9]))])
    assert out["coco_mAP50"] == pytest.approx(51 / 101)
    assert out["mAP50"] == pytest.approx(0.495)
    assert out["recall"] == pytest.approx(0.5) and out["precision"] == pytest.approx(1.0)


def test_iou_064_counts_at_three_thresholds() -> None:
    """An 8x8 prediction inside a 10x10 object: IoU 64/100 = 0.64, a TP at 0.50, 0.55 and 0.60
    only, so COCO mAP50-95 = 3 of 10 thresholds at AP 1 = 0.3, and mAP50 = 1."""
    out = run([(gt(A), pred([rect(0, 0, 8, 8)], [0.7]))])
    assert out["coco_mAP50"] == pytest.approx(1.0)
    assert out["coco_mAP50_95"] == pytest.approx(0.3)
    assert out["mAP50_95"] == pytest.approx(0.3 * 0.995)


def test_wrong_class_and_class_mean() -> None:
    """Class 0: A found; class 1: B detected as class 0 (an FP for class 0, a miss for class 1).
    Class 0 PR: A's detection (1, 1) then the FP (1, 0.5): AP 1 (COCO). Class 1: AP 0.
    The mean over the two classes with ground truth: 0.5. A class with predictions and no ground
    truth (here none) would be ignored."""
    out = run([(gt(A, B, classes=[0, 1]), pred([A, B], [0.9, 0.8], [0, 0]))])
    assert out["coco_mAP50"] == pytest.approx(0.5)
    assert out["per_class"]["cloud"]["mAP50"] == pytest.approx(0.995)
    assert out["per_class"]["other"]["mAP50"] == 0.0
    assert out["per_class"]["other"]["instances"] == 1


def test_duplicate_is_a_false_positive() -> None:
    """Two detections of the same object: the first (0.9) claims it, the second (0.3) is an FP:
    PR (1, 1), (1, 0.5), so AP is unchanged (COCO 1.0).

    Precision at max F1, Ultralytics' way: P and R against confidence are interpolated linearly
    between detections, R = 0 above 0.9 and 1 below, P falls linearly from 1 at 0.9 to 0.5 at 0.3.
    F1 falls with the confidence below 0.9, so the 101-tap (0.1-wide) box filter peaks where its
    window just stops covering the zeros above 0.9: at 0.85, where P = 1 - 0.5 * 0.05 / 0.6.
    """
    out = run([(gt(A), pred([A, A], [0.9, 0.3]))])
    assert out["coco_mAP50"] == pytest.approx(1.0)
    assert out["conf_at_max_f1"] == pytest.approx(0.85, abs=2e-3)
    assert out["precision"] == pytest.approx(1 - 0.5 * 0.05 / 0.6, abs=2e-3)
    assert out["recall"] == pytest.approx(1.0)


def test_pixel_metrics_pooled_and_conf_filtered() -> None:
    """GT A (100 px). Prediction rect(2, 0, 12, 8): 80 px, 64 inside A (x 2..9, y 0..7). Another
    image: GT B (300 px), prediction B exactly (300). Pooled: TP 364, FP 16, FN 36 ->
    P 364/380, R 364/400, IoU 364/416, F1 728/780. A third detection scored 0.1 (< pixel_conf
    0.25) covering the whole image must not enter the pixel counts."""
    full = np.ones((H, W), bool)
    out = run([(gt(A), pred([rect(2, 0, 12, 8), full], [0.9, 0.1])), (gt(B), pred([B], [0.9]))])
    assert out["pixel_precision"] == pytest.approx(364 / 380)
    assert out["pixel_recall"] == pytest.approx(364 / 400)
    assert out["pixel_iou"] == pytest.approx(364 / 416)
    assert out["pixel_f1"] == pytest.approx(728 / 780)


def test_pixel_scores_empty() -> None:
    assert pixel_scores(0, 0, 0)["pixel_iou"] == 1.0  # nothing labelled, nothing predicted
    assert pixel_scores(0, 5, 0)["pixel_precision"] == 0.0
    assert pixel_scores(0, 0, 5)["pixel_precision"] == 0.0


def test_background_images_only_add_false_positives() -> None:
    """A background image with one detection (0.95) ranked above the true positive (0.8) of the
    other image: the same PR points as ``test_fp_scored_above_tp`` -> COCO AP 0.5."""
    empty = SimpleNamespace(masks=np.zeros((0, H, W), bool), classes=np.zeros(0, int))
    out = run([(empty, pred([B], [0.95])), (gt(A), pred([A], [0.8]))])
    assert out["coco_mAP50"] == pytest.approx(0.5)
    assert out["images"] == 2 and out["instances"] == 1


def test_max_det_keeps_highest_scores() -> None:
    ev = SegmentationEvaluator(max_det=1)
    ev.process(gt(A), pred([B, A], [0.2, 0.9]))  # only A (0.9) is kept
    out = ev.evaluate()
    assert out["predictions"] == 1 and out["coco_mAP50"] == pytest.approx(1.0)


def test_reset_forgets() -> None:
    ev = SegmentationEvaluator()
    ev.process(gt(A), pred([B], [0.9]))
    ev.reset()
    ev.process(gt(A), pred([A], [0.9]))
    assert ev.evaluate()["coco_mAP50"] == pytest.approx(1.0)


def test_shape_mismatch_is_refused() -> None:
    ev = SegmentationEvaluator()
    with pytest.raises(ShapeError, match=r"pred\.masks"):
        wrong_size = np.zeros((1, H + 1, W), bool)
        ev.process(gt(A), Segmentation(np.zeros((1, 4)), np.ones(1), np.zeros(1, int), wrong_size))
    with pytest.raises(ShapeError, match=r"pred\.scores"):
        ev.process(gt(A), Segmentation(np.zeros((1, 4)), np.ones(2), np.zeros(1, int), A[None]))


def test_state_is_small() -> None:
    """process() keeps flags and scores, never masks: no stored array is image-sized."""
    ev = SegmentationEvaluator()
    big = np.zeros((5, 400, 600), bool)
    big[:, 100:200, 100:300] = True
    g = SimpleNamespace(masks=big[:2], classes=np.zeros(2, int))
    for _ in range(3):
        scores = np.linspace(0.9, 0.5, 5)
        ev.process(g, Segmentation(masks_to_boxes(big), scores, np.zeros(5, int), big))
    for arrs in (ev._tp_mask, ev._tp_box, ev._conf, ev._pred_cls, ev._target_cls):
        assert all(a.size <= 50 for a in arrs)


def test_curves_available() -> None:
    ev = SegmentationEvaluator()
    ev.process(gt(A, B), pred([A, rect(15, 15, 25, 25)], [0.9, 0.5]))
    ev.evaluate()
    c = ev.curves("mask")
    assert c["precision_recall"].shape == (1, 1000) and c["x"].shape == (1000,)
    pr = c["precision_recall"][0]
    assert pr[0] == pytest.approx(1.0) and pr[-1] == 0.0 and np.all(np.diff(pr) <= 1e-12)
    assert c["f1_conf"].max() == pytest.approx(2 * 0.5 / 1.5, abs=1e-3)  # P 1, R 0.5 at conf 0.9
    with pytest.raises(ValueError):
        ev.curves("polygon")


def test_matching_greedy_by_confidence() -> None:
    """Detection 0 (higher score) overlaps GT 0 at 0.6 and GT 1 at 0.9; detection 1 overlaps
    GT 1 at 0.8. At 0.5, detection 0 takes GT 1 (its best), detection 1 then finds GT 1 claimed
    and GT 0 at IoU 0 -> FP. At 0.85 detection 0 still takes GT 1 (0.9), detection 1 misses."""
    iou = np.array([[0.6, 0.9], [0.0, 0.8]])
    tp = match_predictions(iou, np.array([0, 0]), np.array([0, 0]), np.array([0.5, 0.85, 0.95]))
    assert tp.tolist() == [[True, True, False], [False, False, False]]


def test_iou_helpers() -> None:
    iou = box_iou(np.array([[0, 0, 10, 10]]), np.array([[5, 0, 15, 10]]))
    assert iou[0, 0] == pytest.approx(50 / 150)
    assert mask_iou(A[None], rect(0, 0, 8, 8)[None])[0, 0] == pytest.approx(0.64)
    assert masks_to_boxes(B[None]).tolist() == [[30, 20, 50, 35]]
    assert masks_to_boxes(np.zeros((1, H, W), bool)).tolist() == [[0, 0, 0, 0]]


def test_ap_functions_direct() -> None:
    rec, prec = np.array([0.5, 1.0]), np.array([1.0, 1.0])
    assert ap_coco(rec, prec) == pytest.approx(1.0)
    assert ap_ultralytics(rec, prec)[0] == pytest.approx(0.995)
    res = ap_per_class(np.zeros((0, 10), bool), np.zeros(0), np.zeros(0), np.array([0, 0]))
    assert res.map50() == 0.0 and res.mp == 0.0
    none = ap_per_class(np.zeros((0, 10), bool), np.zeros(0), np.zeros(0), np.zeros(0))
    assert none.map50_95() == 0.0  # no ground truth at all: 0, as Ultralytics


def test_numpy_mask_iou_equals_pycocotools(scene) -> None:
    """The evaluator's extent-cropped numpy IoU against pycocotools' RLE IoU, on random
    ellipses (overlapping, disjoint, touching), with a reordering index."""
    from skysense.metrics.matching import encode_masks, rle_iou

    gts, preds = scene
    checked = 0
    for g, p in zip(gts, preds, strict=True):
        order = np.argsort(-p.scores)
        ours = mask_iou(p.masks, g.masks, order)
        ref = rle_iou(encode_masks(p.masks[order]), encode_masks(g.masks))
        np.testing.assert_allclose(ours, ref, atol=1e-12)
        checked += int((ref > 0).sum())
    assert checked > 40
