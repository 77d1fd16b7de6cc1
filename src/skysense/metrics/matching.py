"""IoU matrices and the matching of detections to ground truth, per image.

Mask IoU goes through pycocotools' run-length encoding (the COCO reference implementation,
exact pixel counts, and small: an RLE is a few hundred bytes where the mask is megabytes).
Box IoU is plain numpy with the COCO convention (continuous coordinates, no +1).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pycocotools import mask as mask_utils

from skysense.core.errors import ShapeError


def encode_masks(masks: np.ndarray) -> list[dict]:
    """COCO RLEs of (N, H, W) masks, encoded one at a time so no (H, W, N) copy is made."""
    masks = np.asarray(masks)
    if masks.ndim != 3:
        raise ShapeError("masks", masks.shape, ["N", "H", "W"])
    return [mask_utils.encode(np.asfortranarray(m.astype(np.uint8, copy=False))[:, :, None])[0]
            for m in masks]


def rle_iou(pred: Sequence[dict], gt: Sequence[dict]) -> np.ndarray:
    """(N, M) IoU between prediction and ground-truth RLEs (no crowd regions)."""
    if len(pred) == 0 or len(gt) == 0:
        return np.zeros((len(pred), len(gt)))
    iou = mask_utils.iou(list(pred), list(gt), [0] * len(gt))
    return np.asarray(iou, float).reshape(len(pred), len(gt))


def mask_iou(pred_masks: np.ndarray, gt_masks: np.ndarray) -> np.ndarray:
    """(N, M) IoU between (N, H, W) and (M, H, W) boolean masks."""
    return rle_iou(encode_masks(pred_masks), encode_masks(gt_masks))


def masks_to_boxes(masks: np.ndarray) -> np.ndarray:
    """(N, 4) xyxy boxes enclosing each mask's pixels (x2, y2 exclusive); zeros for an empty mask.

    This is the extent of the pixel squares, the same box pycocotools' ``toBbox`` gives in xywh.
    """
    masks = np.asarray(masks, bool)
    if masks.ndim != 3:
        raise ShapeError("masks", masks.shape, ["N", "H", "W"])
    boxes = np.zeros((len(masks), 4))
    for i, m in enumerate(masks):
        rows = np.flatnonzero(m.any(1))
        if rows.size == 0:
            continue
        cols = np.flatnonzero(m.any(0))
        boxes[i] = (cols[0], rows[0], cols[-1] + 1, rows[-1] + 1)
    return boxes


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) IoU between (N, 4) and (M, 4) xyxy boxes; 0 where the union is empty."""
    a = np.asarray(a, float).reshape(-1, 4)
    b = np.asarray(b, float).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(np.clip(a[:, 2:] - a[:, :2], 0, None), axis=1)
    area_b = np.prod(np.clip(b[:, 2:] - b[:, :2], 0, None), axis=1)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def match_predictions(iou: np.ndarray, pred_classes: np.ndarray, gt_classes: np.ndarray,
                      thresholds: np.ndarray) -> np.ndarray:
    """TP flags of detections, matched greedily in descending confidence at each IoU threshold.

    This is the matching of pycocotools (``COCOeval.evaluateImg``) and of ultralytics 8.4
    (``BaseValidator.match_predictions``): each detection, in the order given, takes the
    unclaimed ground truth of its class with the highest IoU, and is a true positive if that
    IoU reaches the threshold; the ground truth is then claimed at that threshold.

    Args:
        iou: (N, M) IoU of N detections (sorted by descending confidence) and M ground truths.
        pred_classes: (N,) detection classes.
        gt_classes: (M,) ground-truth classes.
        thresholds: (T,) IoU thresholds.

    Returns:
        (N, T) bool.
    """
    iou = np.asarray(iou, float)
    n, m = iou.shape
    thresholds = np.asarray(thresholds, float)
    correct = np.zeros((n, len(thresholds)), bool)
    if n == 0 or m == 0:
        return correct
    iou = np.where(np.asarray(pred_classes)[:, None] == np.asarray(gt_classes)[None, :], iou, 0.0)
    claimed = np.zeros((m, len(thresholds)), bool)
    cols = np.arange(len(thresholds))
    for j in np.flatnonzero(iou.max(1) >= thresholds.min()):
        available = np.where(claimed, -1.0, iou[j][:, None])  # (M, T)
        k = available.argmax(0)
        hit = available[k, cols] >= thresholds
        correct[j] = hit
        claimed[k[hit], cols[hit]] = True
    return correct
