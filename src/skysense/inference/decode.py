"""Decoding YOLOv8-seg outputs into instances: detections, then masks mapped to the image.

Pure numpy/OpenCV functions, one step each, in the order Ultralytics' predictor runs them
(``reference/yolov8-seg-format.md`` sections 3.2 to 3.4), so a Ultralytics-exported ONNX file gives
the same instances here as in ``YOLO(...).predict(retina_masks=True)``:

1. raw layout (C, A): candidates with best class score > conf, xywh -> xyxy, best class (or
   every class > conf with ``multi_label``), at most ``max_nms`` by score, class-aware NMS,
   ``max_det``; end-to-end layout (K, 6 + 32): rows with score > conf, the first ``max_det``;
2. boxes mapped back through the letterbox (``scale_boxes``);
3. masks: logits = coeffs @ protos at proto resolution; upsampled by 1, 2 or 4 so the letterbox
   padding falls on whole pixels; the padding cropped away; bilinear resize to the image;
   logit > 0 (sigmoid > 0.5); zeroed outside the image-space box. Upsample before threshold
   and crop, never crop first (pitfall 4).
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from skysense.formats.model import CLASS_OFFSET_PX, PROTO_DOWNSAMPLE, Letterbox, letterbox_params
from skysense.inference.nms import batched_nms

#: Ultralytics' cap on the boxes entering NMS.
MAX_NMS = 30000
#: Float pixels handled per cv2.resize chunk of masks (bounds the float intermediate).
_PIXEL_BUDGET = 16_000_000


@dataclass
class Detections:
    """Detections of one image before masks: boxes in network-input pixels.

    Attributes:
        boxes: (N, 4) float32 xyxy.
        scores: (N,) float32.
        classes: (N,) int64.
        coeffs: (N, 32) float32 mask coefficients.
    """

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    coeffs: np.ndarray

    @classmethod
    def empty(cls, nm: int) -> Detections:
        """No detections, with ``nm`` mask coefficients each (the shapes stay consistent)."""
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64),
                   np.zeros((0, nm), np.float32))

    def take(self, idx: np.ndarray) -> Detections:
        """The detections at ``idx`` (an index array or a boolean mask), every field alike."""
        return Detections(self.boxes[idx], self.scores[idx], self.classes[idx], self.coeffs[idx])


def xywh_to_xyxy(xywh: np.ndarray) -> np.ndarray:
    """(N, 4) centre x, y, width, height -> x1, y1, x2, y2."""
    out = np.empty_like(xywh)
    half = xywh[:, 2:4] / 2
    out[:, 0:2] = xywh[:, 0:2] - half
    out[:, 2:4] = xywh[:, 0:2] + half
    return out


def decode_raw(pred: np.ndarray, nc: int, conf: float, iou: float, max_det: int,
               agnostic: bool = False, multi_label: bool = False,
               classes: tuple[int, ...] | None = None) -> Detections:
    """Decode one image's raw head output (4 + nc + nm, A) with NMS.

    Args:
        pred: (4 + nc + nm, A) float32: xywh in input pixels, sigmoid class scores, coefficients.
        nc: number of classes.
        conf: keep scores strictly above this.
        iou: NMS IoU threshold.
        max_det: keep at most this many after NMS.
        agnostic: one NMS over all classes instead of one per class.
        multi_label: one candidate per (anchor, class) above ``conf`` (Ultralytics' validation).
        classes: keep only these class ids.
    """
    nm = pred.shape[0] - 4 - nc
    cls_scores = pred[4:4 + nc]
    cand = np.flatnonzero(cls_scores.max(axis=0) > conf)
    if len(cand) == 0:
        return Detections.empty(nm)
    x = pred[:, cand].T.astype(np.float32, copy=False)  # (n, C), anchor order kept
    boxes = xywh_to_xyxy(x[:, :4])
    scores_all = x[:, 4:4 + nc]
    coeffs = x[:, 4 + nc:]
    if multi_label and nc > 1:
        i, j = np.nonzero(scores_all > conf)
        det = Detections(boxes[i], scores_all[i, j], j.astype(np.int64), coeffs[i])
    else:
        j = scores_all.argmax(axis=1)
        s = scores_all[np.arange(len(j)), j]
        det = Detections(boxes, s, j.astype(np.int64), coeffs).take(np.flatnonzero(s > conf))
    if classes is not None:
        det = det.take(np.flatnonzero(np.isin(det.classes, np.asarray(classes))))
    if len(det.scores) > MAX_NMS:
        det = det.take(np.argsort(-det.scores, kind="stable")[:MAX_NMS])
    keep = batched_nms(det.boxes, det.scores, det.classes, iou, CLASS_OFFSET_PX, agnostic)
    return det.take(keep[:max_det])


def decode_end2end(rows: np.ndarray, conf: float, max_det: int,
                   classes: tuple[int, ...] | None = None) -> Detections:
    """Decode one image's end-to-end output (K, 6 + nm): rows are final, no NMS.

    Rows are [x1, y1, x2, y2, score, class, coeffs...] in input pixels, sorted by score; zero
    padding after the last detection is removed by the score filter.
    """
    rows = rows.astype(np.float32, copy=False)
    keep = rows[:, 4] > conf
    if classes is not None:
        keep &= np.isin(rows[:, 5].astype(np.int64), np.asarray(classes))
    r = rows[np.flatnonzero(keep)[:max_det]]
    return Detections(r[:, :4].copy(), r[:, 4].copy(), r[:, 5].astype(np.int64), r[:, 6:].copy())


@lru_cache(maxsize=1)
def _blas_controller() -> object:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # finds the loaded BLAS libraries once


def one_blas_thread() -> AbstractContextManager:
    """BLAS limited to one thread for the mask product (about 0.5 ms to enter).

    Why: a multi-threaded OpenBLAS leaves its worker threads spinning after the product, and
    on a 2-core machine they took the cores from the next frame's onnxruntime run: with one
    detection per frame, 640x640 frames took 96 ms instead of 46 ms. One thread computes the
    (N, 32) x (32, 25600) product in well under a millisecond per mask.
    """
    return _blas_controller().limit(limits=1, user_api="blas")


def _upsample_factor(box: Letterbox) -> int:
    """Smallest of 1, 2, 4 that puts the letterbox padding on whole proto pixels.

    Total pads and their top/left halves must all be multiples of PROTO_DOWNSAMPLE / f,
    the same rule as Ultralytics' ``process_mask_native``.
    """
    (hin, win), (nh, nw) = box.input_shape, box.new_shape
    dh, dw = hin - nh, win - nw
    for f in (1, 2, 4):
        unit = PROTO_DOWNSAMPLE // f
        if all(v % unit == 0 for v in (dh, dw, dh // 2, dw // 2)):
            return f
    return PROTO_DOWNSAMPLE


def _resize_stack(stack: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    """Bilinear (half-pixel centres, as torch's align_corners=False) resize of (h, w, K) floats."""
    h, w = size_hw
    if stack.shape[:2] == (h, w):
        return stack
    out = cv2.resize(stack, (w, h), interpolation=cv2.INTER_LINEAR)
    return out[..., None] if out.ndim == 2 else out


def crop_to_boxes(masks: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Zero each (H, W) mask outside its box: keep columns x1 <= c < x2 and rows y1 <= r < y2."""
    _, h, w = masks.shape
    cols = np.arange(w, dtype=np.float32)
    rows = np.arange(h, dtype=np.float32)
    for k, (x1, y1, x2, y2) in enumerate(boxes.astype(np.float32)):
        masks[k] &= ((rows >= y1) & (rows < y2))[:, None] & ((cols >= x1) & (cols < x2))[None, :]
    return masks


def assemble_masks(protos: np.ndarray, coeffs: np.ndarray, boxes_img: np.ndarray,
                   box: Letterbox) -> np.ndarray:
    """Instance masks in original-image pixels.

    Args:
        protos: (nm, mh, mw) float32 prototypes of one image.
        coeffs: (N, nm) float32 coefficients.
        boxes_img: (N, 4) xyxy boxes already mapped to the original image.
        box: the letterbox that made the network input.

    Returns:
        (N, h0, w0) bool.
    """
    h0, w0 = box.orig_shape
    n = len(coeffs)
    out = np.zeros((n, h0, w0), dtype=bool)
    if n == 0:
        return out
    nm, mh, mw = protos.shape
    with one_blas_thread():
        logits = (coeffs.astype(np.float32) @ protos.reshape(nm, -1).astype(np.float32))
    logits = logits.reshape(n, mh, mw).transpose(1, 2, 0)  # (mh, mw, N) for cv2
    f = _upsample_factor(box)
    # Content region at f x proto resolution, by the letterbox rule applied at that resolution.
    inner = letterbox_params((h0, w0), (mh * f, mw * f))
    t, le = inner.top, inner.left
    bh, bw = inner.new_shape
    chunk = max(1, min(512, _PIXEL_BUDGET // (h0 * w0 + f * f * mh * mw)))
    for s in range(0, n, chunk):
        part = np.ascontiguousarray(logits[..., s:s + chunk])
        if f > 1:
            part = _resize_stack(part, (mh * f, mw * f))
        part = np.ascontiguousarray(part[t:t + bh, le:le + bw])
        part = _resize_stack(part, (h0, w0))
        out[s:s + part.shape[2]] = (part > 0).transpose(2, 0, 1)
    return crop_to_boxes(out, boxes_img)
