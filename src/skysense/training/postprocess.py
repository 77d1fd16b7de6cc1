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
from skysense.formats.segmentation import Segmentation

MAX_NMS = 30000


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

    Each mask is ``coeffs @ protos`` resampled bilinearly from the un-padded part of the
    letterbox to the original pixels, thresholded at logit > 0 and kept only at pixel indices
    x1 <= c < x2, y1 <= r < y2 of its box (Ultralytics' crop_mask). Only the box window is
    resampled: what lies outside is zero by the crop anyway, and a full-frame resample of
    every low-confidence detection made validation slower than training.

    Args:
        coeffs: (N, nm) mask coefficients.
        proto: (nm, mh, mw) prototypes of the image.
        boxes_orig: (N, 4) xyxy boxes in original-image pixels (for the crop).
        box: the letterbox that made the input.

    Returns:
        (N, h0, w0) bool.
    """
    h0, w0 = box.orig_shape
    n = coeffs.shape[0]
    out = torch.zeros((n, h0, w0), dtype=torch.bool, device=proto.device)
    if n == 0:
        return out
    nm, mh, mw = proto.shape
    s = PROTO_DOWNSAMPLE
    # original pixel j samples proto (pixel-edge) coordinate pad/4 + (j + 0.5) * new/(4 * orig):
    # the content window edge may fall mid-pixel, as with Ultralytics' scale_masks(ratio_pad)
    ox, oy = box.left / s, box.top / s
    kx, ky = box.new_shape[1] / s / w0, box.new_shape[0] / s / h0
    logits = (coeffs @ proto.reshape(nm, -1)).reshape(n, 1, mh, mw)
    win = torch.ceil(boxes_orig.float()).long().cpu()
    win[:, 0::2] = win[:, 0::2].clamp(0, w0)
    win[:, 1::2] = win[:, 1::2].clamp(0, h0)
    for i, (c0, r0, c1, r1) in enumerate(win.tolist()):
        if c1 <= c0 or r1 <= r0:
            continue
        cols = torch.arange(c0, c1, device=proto.device, dtype=logits.dtype)
        rows = torch.arange(r0, r1, device=proto.device, dtype=logits.dtype)
        gx = (ox + (cols + 0.5) * kx) / mw * 2 - 1
        gy = (oy + (rows + 0.5) * ky) / mh * 2 - 1
        grid = torch.stack(torch.meshgrid(gy, gx, indexing="ij")[::-1], -1)[None]
        sampled = F.grid_sample(
            logits[i : i + 1], grid, mode="bilinear", padding_mode="border", align_corners=False
        )
        out[i, r0:r1, c0:c1] = sampled[0, 0] > 0
    return out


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
