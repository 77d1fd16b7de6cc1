"""Non-maximum suppression in numpy, with torchvision's semantics.

Written by hand because the runtime may not import torch (torchvision's ``nms`` is the reference
Ultralytics uses) and OpenCV's ``cv2.dnn.NMSBoxes`` differs in details that change which box
survives (it adds a score threshold, works in integer-rounded Rect2d in older builds, and its
IoU uses its own area convention). Here, as in torchvision: boxes sorted by score descending
(stable), area = (x2 - x1) * (y2 - y1), a box is dropped when its IoU with a kept, higher-scoring
box is strictly greater than the threshold, arithmetic in float32.
"""

from __future__ import annotations

import numpy as np


def box_iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """IoU of one xyxy box (4,) with many (M, 4), float32."""
    box = box.astype(np.float32, copy=False)
    boxes = boxes.astype(np.float32, copy=False)
    iw = np.clip(np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0]), 0, None)
    ih = np.clip(np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1]), 0, None)
    inter = iw * ih
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    union = area + areas - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return iou.astype(np.float32, copy=False)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Greedy NMS.

    Args:
        boxes: (N, 4) xyxy.
        scores: (N,) confidence.
        iou_threshold: boxes overlapping a kept box by more than this are suppressed.

    Returns:
        Indices of the kept boxes, in descending score order.
    """
    n = len(scores)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(-np.asarray(scores, dtype=np.float32), kind="stable")
    boxes = np.asarray(boxes, dtype=np.float32)[order]
    alive = np.ones(n, dtype=bool)
    keep: list[int] = []
    for i in range(n):
        if not alive[i]:
            continue
        keep.append(i)
        rest = np.flatnonzero(alive[i + 1:]) + i + 1
        if len(rest):
            alive[rest[box_iou(boxes[i], boxes[rest]) > iou_threshold]] = False
    return order[np.asarray(keep, dtype=np.int64)]


def batched_nms(boxes: np.ndarray, scores: np.ndarray, classes: np.ndarray,
                iou_threshold: float, class_offset: float, agnostic: bool = False) -> np.ndarray:
    """NMS within each class (or across classes when ``agnostic``).

    Classes are separated as Ultralytics does: each box is shifted by ``class * class_offset``
    pixels, so boxes of different classes never overlap, and one NMS runs over all of them.
    """
    if agnostic or len(boxes) == 0:
        return nms(boxes, scores, iou_threshold)
    shift = (np.asarray(classes, dtype=np.float32) * np.float32(class_offset))[:, None]
    return nms(np.asarray(boxes, dtype=np.float32) + shift, scores, iou_threshold)
