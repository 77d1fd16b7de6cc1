"""Recall of the clouds that matter, at the threshold the runtime really uses.

mAP averages over every threshold; an avoidance unit sees one. ``OperatingRecall`` counts the
ground-truth clouds of at least ``min_area`` pixels (32² by default: COCO's medium and large)
that a detection scoring at least ``conf`` covers with mask IoU >= ``iou``, matched one to one
in descending score, as COCO matches. ``miss_kinds`` says why each one it does not count was
missed, which decides the remedy: a lower threshold, instance splitting, or more data.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skysense.metrics.matching import mask_iou


def matched_ground_truth(iou: np.ndarray, threshold: float) -> np.ndarray:
    """(M,) bool: which ground truths a detection claims, greedily in the rows' order.

    Args:
        iou: (N, M) IoU of N detections (sorted by descending score) and M ground truths.
        threshold: the IoU a match needs.
    """
    iou = np.asarray(iou, float)
    claimed = np.zeros(iou.shape[1], bool)
    for row in iou:
        free = np.where(claimed, -1.0, row)
        if free.size and free.max() >= threshold:
            claimed[int(free.argmax())] = True
    return claimed


class OperatingRecall:
    """Accumulates, over images, the share of large ground-truth clouds found at ``conf``.

    Args:
        conf: the operating threshold (a detection below it does not exist for the runtime).
        min_area: ground-truth masks smaller than this many pixels are not counted.
        iou: mask IoU a detection needs to find a cloud.
    """

    def __init__(self, conf: float, min_area: int = 32 * 32, iou: float = 0.5) -> None:
        self.conf, self.min_area, self.iou = float(conf), int(min_area), float(iou)
        self.found = 0
        self.total = 0

    def process(self, gt: Any, pred: Any) -> None:
        """One image: ``gt.masks`` (M, H, W) bool; ``pred.masks`` (N, H, W), ``pred.scores``."""
        gt_masks = np.asarray(gt.masks, bool)
        large = gt_masks.reshape(len(gt_masks), -1).sum(1) >= self.min_area if gt_masks.size \
            else np.zeros(len(gt_masks), bool)
        if not large.any():
            return
        scores = np.asarray(pred.scores, float).reshape(-1)
        keep = np.flatnonzero(scores >= self.conf)
        keep = keep[np.argsort(-scores[keep], kind="mergesort")]
        claimed = np.zeros(len(gt_masks), bool)
        if keep.size:
            claimed = matched_ground_truth(mask_iou(pred.masks, gt_masks, keep), self.iou)
        self.found += int(np.count_nonzero(claimed & large))
        self.total += int(np.count_nonzero(large))

    def evaluate(self) -> dict[str, float | int]:
        """``recall`` (NaN without large clouds), ``found``, ``instances``, and the settings."""
        recall = self.found / self.total if self.total else float("nan")
        return {"recall": recall, "found": self.found, "instances": self.total,
                "conf": self.conf, "min_area": self.min_area, "iou": self.iou}


#: Why a large cloud was not found, in the order :func:`miss_kinds` tests them.
MISS_KINDS = ("taken", "split", "merged", "missed", "partial")


def miss_kinds(pred_masks: np.ndarray, scores: np.ndarray, gt_masks: np.ndarray, conf: float,
               min_area: int = 32 * 32, iou: float = 0.5) -> list[str]:
    """Per ground truth: ``"found"``, ``"small"`` (under ``min_area``) or why it was missed.

    Only detections scoring at least ``conf`` exist, as in :class:`OperatingRecall`, whose
    matching decides ``"found"``. A miss is, tested in this order:

    - ``taken``: a detection reaches ``iou`` with it but was matched to another cloud;
    - ``split``: two or more detections lying mostly (over half their pixels) inside it
      together reach ``iou``;
    - ``merged``: one detection covers at least 70 % of it, so it is too large (IoU < ``iou``
      means over 1.4 times the cloud's area): the cloud was joined to its neighbours;
    - ``missed``: all detections together cover under 20 % of it;
    - ``partial``: the rest (a detection too small or shifted).

    Args:
        pred_masks: (N, H, W) bool; scores: (N,); gt_masks: (M, H, W) bool.
    """
    gt = np.asarray(gt_masks, bool)
    areas = gt.sum(axis=(1, 2))
    scores = np.asarray(scores, float).reshape(-1)
    keep = np.flatnonzero(scores >= conf)
    keep = keep[np.argsort(-scores[keep], kind="mergesort")]
    pm = np.asarray(pred_masks, bool)[keep] if keep.size else np.zeros((0, *gt.shape[1:]), bool)
    ious = mask_iou(pm, gt) if keep.size and len(gt) else np.zeros((len(pm), len(gt)))
    claimed = matched_ground_truth(ious, iou)
    pred_area = pm.sum(axis=(1, 2))
    kinds = []
    for j, g in enumerate(gt):
        if areas[j] < min_area:
            kinds.append("small")
            continue
        if claimed[j]:
            kinds.append("found")
            continue
        inter = (pm & g).sum(axis=(1, 2))
        inside = pm[inter > 0.5 * np.maximum(pred_area, 1)]
        union = inside.any(0) if len(inside) else np.zeros_like(g)
        if len(pm) and ious[:, j].max() >= iou:
            kinds.append("taken")
        elif len(inside) >= 2 and (union & g).sum() >= iou * (union | g).sum():
            kinds.append("split")
        elif len(pm) and inter.max() >= 0.7 * areas[j]:
            kinds.append("merged")
        elif (pm.any(0) & g).sum() < 0.2 * areas[j]:
            kinds.append("missed")
        else:
            kinds.append("partial")
    return kinds
