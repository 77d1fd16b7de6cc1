"""Cloud segmentation metrics: instance masks and boxes as ``yolo val`` reports them, plus pixels.

``SegmentationEvaluator`` follows detectron2's ``DatasetEvaluator`` shape, ``reset()`` /
``process(gt, pred)`` / ``evaluate() -> dict``, so one evaluator scores the classical baseline,
a torch checkpoint and an ONNX session alike. It is memory-lean: ``process`` computes the
image's IoU matrices and matches at once and keeps only TP flags, scores and classes (a few
bytes per detection) and four pixel counters; no mask outlives its ``process`` call.

Differences from Ultralytics' validator, on purpose:

* Masks are compared at the image's own resolution (what the runtime returns), not at the
  network's prototype resolution (input / 4) in letterbox space, so the figures do not depend
  on the model's input size and the same numbers come out for any segmenter.
* Ground-truth boxes for the box metrics are the extents of the ground-truth masks (what
  pycocotools' ``toBbox`` gives); Ultralytics takes them from the label polygons, which can
  differ by up to a pixel.
* Pixel metrics (not in Ultralytics; the paper's text defines precision and recall on pixels)
  pool TP / FP / FN of the union cloud mask over the dataset, with the instances whose score
  reaches ``pixel_conf`` (0.25, the predict default), because the union of every detection at
  the mAP confidence (0.001) is not a mask anyone would use. Where the ground truth has an
  ``ignore`` map (a dataset's ``ignore_value``, e.g. outside a fisheye lens circle), those
  pixels count in no pixel TP, FP or FN (:func:`pixel_counts`); the instance metrics do not
  use it (the loader already keeps ignored pixels out of every ground-truth instance).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from skysense.core.errors import ShapeError
from skysense.metrics.ap import IOU_THRESHOLDS, APResult, ap_per_class
from skysense.metrics.matching import box_iou, mask_iou, masks_to_boxes, match_predictions


class GroundTruth(Protocol):
    """What ``process`` needs of a sample (``skysense.datasets.Sample`` has it).

    An optional ``ignore`` attribute ((H, W) bool, or None) is read with ``getattr``, so
    objects without one still fit.
    """

    masks: np.ndarray  # (M, H, W) bool
    classes: np.ndarray  # (M,) int


class Prediction(Protocol):
    """What ``process`` needs of a prediction (``skysense.inference.Segmentation`` has it)."""

    boxes: np.ndarray  # (N, 4) xyxy
    scores: np.ndarray  # (N,)
    classes: np.ndarray  # (N,)
    masks: np.ndarray  # (N, H, W) bool


def _ratio(num: int, den: int, all_empty: bool) -> float:
    """num / den; with den 0, 1.0 when ground truth and prediction are both empty, else 0.0."""
    if den > 0:
        return float(num) / float(den)
    return 1.0 if all_empty else 0.0


def pixel_counts(
    pred_mask: np.ndarray, true_mask: np.ndarray, ignore: np.ndarray | None = None
) -> tuple[int, int, int]:
    """Pixel TP, FP and FN of one image's cloud masks, leaving out the ignored pixels.

    Pure and per image, so a benchmark can score images one by one and pool the counts
    (``pixel_scores``), as the evaluator does.

    Args:
        pred_mask: (H, W) bool, predicted cloud.
        true_mask: (H, W) bool, ground-truth cloud.
        ignore: (H, W) bool, pixels that count in none of the three; None: none.

    Returns:
        ``(tp, fp, fn)`` pixel counts.

    Raises:
        ShapeError: the masks differ in shape, or are not 2-D.
    """
    pred = np.asarray(pred_mask, bool)
    true = np.asarray(true_mask, bool)
    if true.ndim != 2:
        raise ShapeError("true_mask", true.shape, ["H", "W"])
    if pred.shape != true.shape:
        raise ShapeError("pred_mask", pred.shape, list(true.shape))
    if ignore is not None:
        keep = ~np.asarray(ignore, bool)
        if keep.shape != true.shape:
            raise ShapeError("ignore", keep.shape, list(true.shape))
        pred, true = pred & keep, true & keep
    tp = int(np.count_nonzero(pred & true))
    return tp, int(np.count_nonzero(pred)) - tp, int(np.count_nonzero(true)) - tp


def pixel_scores(tp: int, fp: int, fn: int) -> dict[str, float]:
    """Pixel precision, recall, IoU and F1 from pooled counts.

    An empty denominator gives 1.0 when nothing was labelled and nothing predicted (perfect
    agreement), else 0.0.
    """
    empty = tp == 0 and fp == 0 and fn == 0
    return {
        "pixel_precision": _ratio(tp, tp + fp, empty),
        "pixel_recall": _ratio(tp, tp + fn, empty),
        "pixel_iou": _ratio(tp, tp + fp + fn, empty),
        "pixel_f1": _ratio(2 * tp, 2 * tp + fp + fn, empty),
    }


class SegmentationEvaluator:
    """Instance (mask and box) and pixel metrics over a dataset.

    Args:
        names: class id -> name, for the per-class table (ids without a name show as numbers).
        max_det: detections kept per image, highest scores first (Ultralytics validates with 300).
        pixel_conf: score an instance needs to enter the union cloud mask of the pixel metrics.
        iou_thresholds: the IoU thresholds of the AP (default 0.50:0.05:0.95).

    Examples:
        >>> ev = SegmentationEvaluator({0: "cloud"})
        >>> for sample in samples:
        ...     ev.process(sample, segmenter(sample.image))
        >>> ev.evaluate()["mAP50"]
    """

    def __init__(self, names: Mapping[int, str] | None = None, max_det: int = 300,
                 pixel_conf: float = 0.25, iou_thresholds: np.ndarray | None = None) -> None:
        self.names = dict(names or {})
        self.max_det = int(max_det)
        self.pixel_conf = float(pixel_conf)
        thresholds = IOU_THRESHOLDS if iou_thresholds is None else iou_thresholds
        self.iou_thresholds = np.asarray(thresholds, float)
        self.reset()

    def reset(self) -> None:
        """Forget every processed image."""
        self._tp_mask: list[np.ndarray] = []
        self._tp_box: list[np.ndarray] = []
        self._conf: list[np.ndarray] = []
        self._pred_cls: list[np.ndarray] = []
        self._target_cls: list[np.ndarray] = []
        self._pixels = np.zeros(3, np.int64)  # tp, fp, fn
        self._images = 0
        self.mask_result: APResult | None = None
        self.box_result: APResult | None = None

    def process(self, gt: GroundTruth, pred: Prediction) -> None:
        """Match one image's predictions to its ground truth and keep the per-detection flags.

        Args:
            gt: the labelled sample: ``masks`` (M, H, W) bool, ``classes`` (M,), and
                optionally ``ignore`` (H, W) bool: pixels left out of the pixel counts.
            pred: the segmenter's output for that image: ``boxes`` (N, 4) xyxy pixels, ``scores``,
                ``classes``, ``masks`` (N, H, W) bool at the same size as the ground truth.

        Raises:
            ShapeError: the prediction's masks (or the ignore map) are not at the ground
                truth's image size, or the arrays disagree in length.
        """
        gt_masks = np.asarray(gt.masks, bool)
        if gt_masks.ndim != 3:
            raise ShapeError("gt.masks", gt_masks.shape, ["M", "H", "W"])
        size = gt_masks.shape[1:]
        if len(gt_masks) == 0 and getattr(gt, "image", None) is not None:
            size = np.asarray(gt.image).shape[:2]
        gt_cls = np.asarray(gt.classes, int).reshape(-1)
        if len(gt_cls) != len(gt_masks):
            raise ShapeError("gt.classes", gt_cls.shape, [len(gt_masks)])
        masks, scores, classes, boxes = self._checked_prediction(pred, tuple(size))

        # Index, never copy, the prediction's mask stack (it can be hundreds of MB at 1080p).
        order = np.argsort(-scores, kind="mergesort")[: self.max_det]
        scores, classes, boxes = scores[order], classes[order], boxes[order]
        thr = self.iou_thresholds
        iou = mask_iou(masks, gt_masks, order)
        self._tp_mask.append(match_predictions(iou, classes, gt_cls, thr))
        gt_boxes = masks_to_boxes(gt_masks)
        self._tp_box.append(match_predictions(box_iou(boxes, gt_boxes), classes, gt_cls, thr))
        self._conf.append(scores)
        self._pred_cls.append(classes)
        self._target_cls.append(gt_cls)

        gt_union = gt_masks.any(0) if len(gt_masks) else np.zeros(size, bool)
        pred_union = np.zeros(size, bool)
        for i in order[scores >= self.pixel_conf]:
            pred_union |= masks[i]
        self._pixels += pixel_counts(pred_union, gt_union, getattr(gt, "ignore", None))
        self._images += 1

    @staticmethod
    def _checked_prediction(pred: Prediction, size: tuple[int, int]) -> tuple[np.ndarray, ...]:
        masks = np.asarray(pred.masks, bool)
        if masks.ndim != 3 or (len(masks) and masks.shape[1:] != size):
            raise ShapeError("pred.masks", masks.shape, ["N", *size])
        n = len(masks)
        scores = np.asarray(pred.scores, float).reshape(-1)
        classes = np.asarray(pred.classes).astype(int).reshape(-1)
        boxes = np.asarray(pred.boxes, float).reshape(-1, 4)
        named = (("pred.scores", scores), ("pred.classes", classes), ("pred.boxes", boxes))
        for name, arr in named:
            if len(arr) != n:
                raise ShapeError(name, arr.shape, [n, *arr.shape[1:]])
        return masks, scores, classes, boxes

    def _stack(self, flags: list[np.ndarray]) -> tuple[np.ndarray, ...]:
        t = len(self.iou_thresholds)
        tp = np.concatenate(flags) if flags else np.zeros((0, t), bool)
        conf = np.concatenate(self._conf) if self._conf else np.zeros(0)
        pred_cls = np.concatenate(self._pred_cls) if self._pred_cls else np.zeros(0, int)
        target_cls = np.concatenate(self._target_cls) if self._target_cls else np.zeros(0, int)
        return tp.reshape(-1, t), conf, pred_cls, target_cls

    def evaluate(self) -> dict[str, Any]:
        """The metrics over every processed image.

        Returns:
            A flat dict: ``precision, recall, f1, mAP50, mAP50_95, mAP75`` (instance masks,
            Ultralytics definitions), the same with the ``box_`` prefix, ``coco_mAP50,
            coco_mAP50_95`` and ``box_coco_*`` (pycocotools' integration), ``conf_at_max_f1``,
            ``pixel_precision, pixel_recall, pixel_iou, pixel_f1``, ``images, instances,
            predictions`` and ``per_class`` (name -> AP50, AP50-95, P, R, instances).
        """
        out: dict[str, Any] = {}
        for prefix, flags in (("", self._tp_mask), ("box_", self._tp_box)):
            res = ap_per_class(*self._stack(flags))
            if prefix:
                self.box_result = res
            else:
                self.mask_result = res
            out.update({
                f"{prefix}precision": res.mp, f"{prefix}recall": res.mr, f"{prefix}f1": res.mf1,
                f"{prefix}mAP50": res.map50(), f"{prefix}mAP50_95": res.map50_95(),
                f"{prefix}mAP75": res.map75(),
                f"{prefix}coco_mAP50": res.map50("coco"),
                f"{prefix}coco_mAP50_95": res.map50_95("coco"),
                f"{prefix}conf_at_max_f1": res.conf_at_max_f1,
            })
        out.update(pixel_scores(*(int(v) for v in self._pixels)))
        _, conf, _, target_cls = self._stack(self._tp_mask)
        out.update({"images": self._images, "instances": len(target_cls), "predictions": len(conf)})
        out["per_class"] = self._per_class()
        return out

    def _per_class(self) -> dict[str, dict[str, float]]:
        res, box = self.mask_result, self.box_result
        if res is None or box is None:
            return {}
        table = {}
        for i, c in enumerate(res.classes):
            table[self.names.get(int(c), str(int(c)))] = {
                "instances": int(res.n_targets[i]), "predictions": int(res.n_predictions[i]),
                "precision": float(res.precision[i]), "recall": float(res.recall[i]),
                "mAP50": float(res.ap[i, 0]), "mAP50_95": float(res.ap[i].mean()),
                "box_mAP50": float(box.ap[i, 0]), "box_mAP50_95": float(box.ap[i].mean()),
            }
        return table

    def curves(self, kind: str = "mask") -> dict[str, np.ndarray]:
        """Curve data for plots, after ``evaluate()``.

        Args:
            kind: ``"mask"`` or ``"box"``.

        Returns:
            ``x`` (1000,) the grid; ``precision_recall`` (C, 1000) precision against recall
            (x as recall, IoU 0.5); ``precision_conf``, ``recall_conf``, ``f1_conf`` (C, 1000)
            against confidence (x as confidence); ``classes`` (C,); ``ap`` (C, 10).
        """
        if kind not in ("mask", "box"):
            raise ValueError(f"kind must be 'mask' or 'box', got {kind!r}")
        res = self.mask_result if kind == "mask" else self.box_result
        if res is None:
            raise RuntimeError("call evaluate() before curves()")
        return {"x": res.curve_x, "precision_recall": res.pr_curve, "precision_conf": res.p_curve,
                "recall_conf": res.r_curve, "f1_conf": res.f1_curve, "classes": res.classes,
                "ap": res.ap}
