"""Decoding the head in torch: confidence filter, NMS, masks from prototypes, back to the image.

The same rules as Ultralytics' predictor (format notes section 3) and as the ONNX runtime:
strict ``score > conf``, class-aware NMS (torchvision) with boxes offset by class * 7680 px,
at most ``max_det`` detections; masks are ``coeffs @ protos`` logits, cut to the un-padded part
of the letterbox, resized bilinearly to the original image, thresholded at logit > 0 and then
zeroed outside the box (upsample -> threshold -> crop, pitfall 4); empty masks are dropped.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torchvision.ops import nms

from skysense.formats.model import CLASS_OFFSET_PX, PROTO_DOWNSAMPLE, Letterbox, scale_boxes
from skysense.inference.result import Segmentation

MAX_NMS = 30000
MASK_CHUNK = 32  # detections per mask-assembly chunk (bounds the float temporaries)


def xywh2xyxy(b: torch.Tensor) -> torch.Tensor:
    """(..., 4) centre-size boxes to corners."""
    xy, wh = b[..., :2], b[..., 2:] / 2
    return torch.cat((xy - wh, xy + wh), -1)


def non_max_suppression(
    output0: torch.Tensor, nc: int, conf: float = 0.25, iou: float = 0.7, max_det: int = 300
) -> list[torch.Tensor]:
    """Per image, the kept rows ``[x1, y1, x2, y2, score, class, coeffs...]`` in input pixels.

    Args:
        output0: (B, 4 + nc + nm, A), the export-mode detections.
        nc: number of classes.
        conf: keep anchors whose best class score is strictly above this.
        iou: NMS IoU threshold.
        max_det: at most this many detections per image.
    """
    out = []
    for x in output0.transpose(1, 2):  # (A, C)
        scores, cls = x[:, 4 : 4 + nc].max(1)
        keep = scores > conf
        x, scores, cls = x[keep], scores[keep], cls[keep]
        if len(x) > MAX_NMS:
            top = scores.topk(MAX_NMS).indices
            x, scores, cls = x[top], scores[top], cls[top]
        boxes = xywh2xyxy(x[:, :4])
        # class-aware NMS as Ultralytics: boxes of class k are shifted by k * 7680 px
        kept = nms(boxes + cls[:, None].to(boxes.dtype) * CLASS_OFFSET_PX, scores, iou)[:max_det]
        out.append(
            torch.cat(
                (boxes[kept], scores[kept, None], cls[kept, None].to(x.dtype), x[kept, 4 + nc :]), 1
            )
        )
    return out


def assemble_masks(
    coeffs: torch.Tensor, proto: torch.Tensor, boxes_orig: torch.Tensor, box: Letterbox
) -> torch.Tensor:
    """Instance masks at the original image size.

    Args:
        coeffs: (N, nm) mask coefficients.
        proto: (nm, mh, mw) prototypes of the image.
        boxes_orig: (N, 4) xyxy boxes in original-image pixels (for the final crop).
        box: the letterbox that made the input.

    Returns:
        (N, h0, w0) bool.
    """
    h0, w0 = box.orig_shape
    n = coeffs.shape[0]
    if n == 0:
        return torch.zeros((0, h0, w0), dtype=torch.bool, device=proto.device)
    nm, mh, mw = proto.shape
    # the un-padded region in proto pixels (fractional: padding need not be a multiple of 4)
    s = PROTO_DOWNSAMPLE
    y0, x0 = box.top / s, box.left / s
    y1, x1 = (box.top + box.new_shape[0]) / s, (box.left + box.new_shape[1]) / s
    out = []
    # crop as Ultralytics' crop_mask: keep pixel indices x1 <= c < x2, y1 <= r < y2
    cols = torch.arange(w0, device=proto.device, dtype=torch.float32)[None, None, :]
    rows = torch.arange(h0, device=proto.device, dtype=torch.float32)[None, :, None]
    for start in range(0, n, MASK_CHUNK):
        c = coeffs[start : start + MASK_CHUNK]
        logits = (c @ proto.reshape(nm, -1)).reshape(-1, 1, mh, mw)
        region = _crop_resize(logits, (y0, x0, y1, x1), (h0, w0))[:, 0] > 0
        b = boxes_orig[start : start + MASK_CHUNK, :, None, None].float()
        inside = (cols >= b[:, 0]) & (cols < b[:, 2]) & (rows >= b[:, 1]) & (rows < b[:, 3])
        out.append(region & inside)
    return torch.cat(out)


def _crop_resize(
    x: torch.Tensor, region: tuple[float, float, float, float], size: tuple[int, int]
) -> torch.Tensor:
    """Bilinear resample the sub-window (y0, x0, y1, x1) (pixel edges) of x to ``size``.

    Implemented with grid_sample so a window edge that falls mid-pixel (letterbox padding that is
    not a multiple of 4) is sampled exactly, as Ultralytics' scale_masks does with ratio_pad.
    """
    y0, x0, y1, x1 = region
    _, _, mh, mw = x.shape
    h, w = size
    xs = x0 + (torch.arange(w, device=x.device, dtype=x.dtype) + 0.5) * (x1 - x0) / w
    ys = y0 + (torch.arange(h, device=x.device, dtype=x.dtype) + 0.5) * (y1 - y0) / h
    gx = xs / mw * 2 - 1
    gy = ys / mh * 2 - 1
    grid = torch.stack(torch.meshgrid(gy, gx, indexing="ij")[::-1], -1)[None].expand(
        x.shape[0], h, w, 2
    )
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)


def to_segmentation(
    det: torch.Tensor, proto: torch.Tensor, box: Letterbox, nc: int
) -> Segmentation:
    """One image's NMS rows and protos as a Segmentation in original-image pixels."""
    h0, w0 = box.orig_shape
    if len(det) == 0:
        return Segmentation.empty(h0, w0)
    boxes = scale_boxes(det[:, :4].detach().cpu().numpy(), box)
    masks = assemble_masks(det[:, 6:], proto, torch.from_numpy(boxes).to(proto.device), box)
    keep = masks.flatten(1).any(1).cpu().numpy()
    return Segmentation(
        boxes=boxes[keep].astype(np.float64),
        scores=det[:, 4].detach().cpu().numpy()[keep].astype(np.float64),
        classes=det[:, 5].detach().cpu().numpy()[keep].astype(int),
        masks=masks.cpu().numpy()[keep],
    )
