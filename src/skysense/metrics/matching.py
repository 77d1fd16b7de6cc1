"""IoU matrices and the matching of detections to ground truth, per image.

Mask IoU is exact pixel counting in numpy, restricted to the overlap of the masks' extents
(fast at full HD, where pycocotools' RLE path spends most of its time re-ordering each mask to
column-major); pycocotools' RLE IoU stays here as the reference it is tested against. Box IoU
is plain numpy with the COCO convention (continuous coordinates, no +1).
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
    """(N, M) IoU between prediction and ground-truth RLEs with pycocotools (no crowd regions)."""
    if len(pred) == 0 or len(gt) == 0:
        return np.zeros((len(pred), len(gt)))
    iou = mask_utils.iou(list(pred), list(gt), [0] * len(gt))
    return np.asarray(iou, float).reshape(len(pred), len(gt))


def mask_extents(masks: np.ndarray, indices: Sequence[int] | np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Pixel extents and areas of ``masks[indices]`` (all masks by default).

    Returns:
        (K, 4) int ``y0, y1, x0, x1`` (end-exclusive; all 0 for an empty mask) and (K,) areas.
    """
    idx = range(len(masks)) if indices is None else indices
    ext, area = [], []
    for i in idx:
        m = masks[int(i)]
        rows = np.flatnonzero(m.any(1))
        if rows.size == 0:
            ext.append((0, 0, 0, 0))
            area.append(0)
            continue
        y0, y1 = int(rows[0]), int(rows[-1]) + 1
        cols = np.flatnonzero(m[y0:y1].any(0))
        x0, x1 = int(cols[0]), int(cols[-1]) + 1
        ext.append((y0, y1, x0, x1))
        area.append(int(np.count_nonzero(m[y0:y1, x0:x1])))
    return np.array(ext, int).reshape(-1, 4), np.array(area, np.int64)


def mask_iou(pred_masks: np.ndarray, gt_masks: np.ndarray,
             pred_indices: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
    """(N, M) IoU between (N, H, W) and (M, H, W) boolean masks, exact pixel counts.

    Intersections are counted only inside the overlap of the two masks' extents, so the cost
    follows the objects' sizes, not the image's, and the prediction stack is indexed, never
    copied (``pred_indices`` selects and orders its rows). Equal to pycocotools' RLE IoU (a
    test checks it) at a fraction of the time for large images.
    """
    pred_masks, gt_masks = np.asarray(pred_masks), np.asarray(gt_masks)
    for name, m in (("pred_masks", pred_masks), ("gt_masks", gt_masks)):
        if m.ndim != 3:
            raise ShapeError(name, m.shape, ["N", "H", "W"])
    pidx = np.arange(len(pred_masks)) if pred_indices is None else np.asarray(pred_indices, int)
    pe, pa = mask_extents(pred_masks, pidx)
    ge, ga = mask_extents(gt_masks)
    inter = np.zeros((len(pidx), len(gt_masks)))
    for a, i in enumerate(pidx):
        if pa[a] == 0:
            continue
        p = pred_masks[i]
        for j in range(len(gt_masks)):
            y0, y1 = max(pe[a, 0], ge[j, 0]), min(pe[a, 1], ge[j, 1])
            x0, x1 = max(pe[a, 2], ge[j, 2]), min(pe[a, 3], ge[j, 3])
            if ga[j] and y1 > y0 and x1 > x0:
                inter[a, j] = np.count_nonzero(p[y0:y1, x0:x1] & gt_masks[j][y0:y1, x0:x1])
    union = pa[:, None] + ga[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def masks_to_boxes(masks: np.ndarray) -> np.ndarray:
    """(N, 4) xyxy boxes enclosing each mask's pixels (x2, y2 exclusive); zeros for an empty mask.

    This is the extent of the pixel squares, the same box pycocotools' ``toBbox`` gives in xywh.
    """
    masks = np.asarray(masks)
    if masks.ndim != 3:
        raise ShapeError("masks", masks.shape, ["N", "H", "W"])
    ext, _ = mask_extents(masks)
    return ext[:, [2, 0, 3, 1]].astype(float)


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
