"""Mask AP by object size: pycocotools' COCOeval (segm) over COCO's area ranges.

Small clouds are where a segmenter loses most of its mAP (a distant cumulus is a few pixels),
so one overall figure hides what to fix. COCO's ranges are kept as COCO defines them, in the
image's own pixels: small < 32², medium 32²–96², large > 96². Within a range, ground truth
outside it is ignored, and so are the detections matched to ignored ground truth and the
unmatched detections whose area is outside it. That rule set is COCOeval's own, so this module
hands the masks to pycocotools instead of writing the rules a second time; its overall row is
the COCO-style figure that ``SegmentationEvaluator`` reports as ``coco_mAP50`` (tested).
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

import numpy as np

from skysense.core.errors import ShapeError
from skysense.metrics.matching import encode_masks, masks_to_boxes

#: COCO's area ranges (pixels of the image), in the order COCOeval reports them
AREA_RANGES: dict[str, tuple[float, float]] = {
    "all": (0.0, 1e10),
    "small": (0.0, 32.0**2),
    "medium": (32.0**2, 96.0**2),
    "large": (96.0**2, 1e10),
}


def _xywh(b: np.ndarray) -> list[float]:
    return [float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])]


class SizeBreakdown:
    """Collects ground truth and predictions as RLEs; ``evaluate`` runs COCOeval per range.

    Args:
        max_det: predictions kept per image, highest scores first (COCOeval's maxDets).

    Examples:
        >>> sizes = SizeBreakdown(max_det=100)
        >>> for sample in samples:
        ...     sizes.process(sample, segmenter(sample.image))
        >>> sizes.evaluate()["small"]["mAP50"]
    """

    def __init__(self, max_det: int = 100) -> None:
        self.max_det = int(max_det)
        self._images: list[dict] = []
        self._anns: list[dict] = []
        self._dets: list[dict] = []
        self._classes: set[int] = set()

    def process(self, gt: Any, pred: Any) -> None:
        """Add one image: ``gt.masks`` (M, H, W), ``gt.classes``; ``pred.masks`` (N, H, W),
        ``pred.scores``, ``pred.classes``, at the ground truth's size."""
        gt_masks = np.asarray(gt.masks, bool)
        if gt_masks.ndim != 3:
            raise ShapeError("gt.masks", gt_masks.shape, ["M", "H", "W"])
        h, w = gt_masks.shape[1:] if len(gt_masks) else np.asarray(gt.image).shape[:2]
        image_id = len(self._images) + 1
        self._images.append({"id": image_id, "height": int(h), "width": int(w)})
        gt_cls = np.asarray(gt.classes, int).reshape(-1)
        for m, c, rle, box in zip(
            gt_masks, gt_cls, encode_masks(gt_masks), masks_to_boxes(gt_masks), strict=True
        ):
            self._anns.append({
                "id": len(self._anns) + 1, "image_id": image_id, "category_id": int(c),
                "segmentation": rle, "area": float(m.sum()), "bbox": _xywh(box), "iscrowd": 0,
            })
            self._classes.add(int(c))
        masks = np.asarray(pred.masks, bool)
        if len(masks) and masks.shape[1:] != (h, w):
            raise ShapeError("pred.masks", masks.shape, ["N", int(h), int(w)])
        scores = np.asarray(pred.scores, float).reshape(-1)
        order = np.argsort(-scores, kind="mergesort")[: self.max_det]
        classes = np.asarray(pred.classes, int).reshape(-1)
        for i, rle in zip(order, encode_masks(masks[order].reshape(-1, h, w)), strict=True):
            self._dets.append({"image_id": image_id, "category_id": int(classes[i]),
                               "score": float(scores[i]), "segmentation": rle})
            self._classes.add(int(classes[i]))

    def evaluate(self) -> dict[str, dict[str, float]]:
        """Per range: ``instances`` (ground truth in it), ``mAP50`` and ``mAP50_95`` (COCO
        integration; NaN where a range has no ground truth)."""
        from pycocotools.coco import COCO
        from pycocotools.cocoeval import COCOeval

        areas = np.array([a["area"] for a in self._anns], float)
        out: dict[str, dict[str, float]] = {}
        for name, (lo, hi) in AREA_RANGES.items():
            n = int(((areas >= lo) & (areas < hi)).sum()) if len(areas) else 0
            out[name] = {"instances": n, "mAP50": float("nan"), "mAP50_95": float("nan")}
        if not self._anns or not self._dets:
            for row in out.values():
                if row["instances"]:
                    row["mAP50"] = row["mAP50_95"] = 0.0
            return out
        with contextlib.redirect_stdout(io.StringIO()):  # COCOeval prints as it goes
            coco_gt = COCO()
            coco_gt.dataset = {
                "images": self._images,
                "annotations": self._anns,
                "categories": [{"id": c, "name": str(c)} for c in sorted(self._classes)],
            }
            coco_gt.createIndex()
            ev = COCOeval(coco_gt, coco_gt.loadRes(self._dets), "segm")
            ev.params.maxDets = [1, 10, self.max_det]
            ev.params.areaRng = [list(r) for r in AREA_RANGES.values()]
            ev.params.areaRngLbl = list(AREA_RANGES)
            ev.evaluate()
            ev.accumulate()
        prec = ev.eval["precision"]  # (T, R, K, A, M); -1 where a class has no ground truth
        for a, name in enumerate(AREA_RANGES):
            p = prec[:, :, :, a, -1]
            valid = (p > -1).all(axis=(0, 1))
            if out[name]["instances"] and valid.any():
                out[name]["mAP50"] = float(p[0][:, valid].mean())
                out[name]["mAP50_95"] = float(p[:, :, valid].mean())
        return out


#: how the table names each range
RANGE_LABELS = {
    "all": "all",
    "small": "small (< 32² px)",
    "medium": "medium (32²–96²)",
    "large": "large (> 96² px)",
}


def format_sizes(sizes: dict[str, dict[str, float]]) -> str:
    """The by-size table ``skysense eval --by-size`` prints."""
    lines = [f"{'mask AP by size (COCO)':30s} {'inst':>6s} {'mAP50':>8s} {'50-95':>8s}"]
    for name, row in sizes.items():
        lines.append(f"{RANGE_LABELS[name]:30s} {row['instances']:6d} {row['mAP50']:8.3f} "
                     f"{row['mAP50_95']:8.3f}")
    return "\n".join(lines)


__all__ = ["AREA_RANGES", "SizeBreakdown", "format_sizes"]
