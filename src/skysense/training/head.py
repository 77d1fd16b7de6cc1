"""The YOLOv8-seg head: per-level box (DFL), class and mask-coefficient branches and the protos.

Written from ``/work/shared/reference/yolov8-seg-format.md`` (sections 1.2-1.6): the layer
widths, the bias initialisation, the anchor order (stride 8 first, row-major, centres at
+0.5 cell) and the decoded export layout are Ultralytics', so an exported graph has exactly
the output0/output1 of a ``yolo export`` of a YOLOv8-seg model.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from skysense.formats.model import STRIDES  # the model contract's, shared with the runtime
from skysense.training.blocks import ConvBNAct


def make_anchors(
    feats: list[torch.Tensor], strides: tuple[int, ...] = STRIDES
) -> tuple[torch.Tensor, torch.Tensor]:
    """Anchor centres in grid units (A, 2) and their strides (A, 1), levels concatenated.

    The order is Ultralytics' ``make_anchors``: x fastest, then y, then level.
    """
    points, stride_list = [], []
    for f, s in zip(feats, strides, strict=False):
        h, w = f.shape[2], f.shape[3]
        sx = torch.arange(w, device=f.device, dtype=f.dtype) + 0.5
        sy = torch.arange(h, device=f.device, dtype=f.dtype) + 0.5
        gy, gx = torch.meshgrid(sy, sx, indexing="ij")
        points.append(torch.stack((gx, gy), -1).reshape(-1, 2))
        stride_list.append(torch.full((h * w, 1), float(s), device=f.device, dtype=f.dtype))
    return torch.cat(points), torch.cat(stride_list)


def dfl_expectation(box_logits: torch.Tensor, reg_max: int) -> torch.Tensor:
    """DFL decoding: (B, 4*reg_max, A) side-major logits -> (B, 4, A) distances in grid units."""
    b, _, a = box_logits.shape
    prob = box_logits.view(b, 4, reg_max, a).softmax(2)
    bins = torch.arange(reg_max, device=box_logits.device, dtype=box_logits.dtype).view(
        1, 1, reg_max, 1
    )
    return (prob * bins).sum(2)


def dist2bbox(
    distance: torch.Tensor, anchors: torch.Tensor, xywh: bool = True, dim: int = -1
) -> torch.Tensor:
    """(l, t, r, b) distances around anchor points to xywh or xyxy boxes (same units)."""
    lt, rb = distance.chunk(2, dim)
    x1y1 = anchors - lt
    x2y2 = anchors + rb
    if xywh:
        return torch.cat(((x1y1 + x2y2) / 2, x2y2 - x1y1), dim)
    return torch.cat((x1y1, x2y2), dim)


class Proto(nn.Module):
    """Prototypes from P3: Conv3x3 -> ConvTranspose x2 -> Conv3x3 -> Conv1x1 (BN+SiLU), stride 4."""

    def __init__(self, c_in: int, c_hidden: int, c_out: int = 32) -> None:
        super().__init__()
        self.cv1 = ConvBNAct(c_in, c_hidden, 3)
        self.upsample = nn.ConvTranspose2d(c_hidden, c_hidden, 2, 2, 0, bias=True)
        self.cv2 = ConvBNAct(c_hidden, c_hidden, 3)
        self.cv3 = ConvBNAct(c_hidden, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(self.cv2(self.upsample(self.cv1(x))))


def _branch(c_in: int, c_mid: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        ConvBNAct(c_in, c_mid, 3), ConvBNAct(c_mid, c_mid, 3), nn.Conv2d(c_mid, c_out, 1)
    )


class SegmentHead(nn.Module):
    """YOLOv8's ``Segment`` head over P3, P4, P5.

    Args:
        channels: input channels per level (P3, P4, P5).
        nc: number of classes.
        reg_max: DFL bins per side.
        num_masks: mask coefficients per anchor (= prototypes).
        proto_channels: hidden width of the prototype branch.
    """

    def __init__(
        self,
        channels: tuple[int, int, int],
        nc: int,
        reg_max: int = 16,
        num_masks: int = 32,
        proto_channels: int = 64,
    ) -> None:
        super().__init__()
        self.nc, self.reg_max, self.num_masks = nc, reg_max, num_masks
        ch0 = channels[0]
        c2 = max(16, ch0 // 4, 4 * reg_max)
        c3 = max(ch0, min(nc, 100))
        c4 = max(ch0 // 4, num_masks)
        self.cv2 = nn.ModuleList(_branch(c, c2, 4 * reg_max) for c in channels)
        self.cv3 = nn.ModuleList(_branch(c, c3, nc) for c in channels)
        self.cv4 = nn.ModuleList(_branch(c, c4, num_masks) for c in channels)
        self.proto = Proto(ch0, proto_channels, num_masks)
        self.bias_init()

    def bias_init(self) -> None:
        """Box bias 2.0; class bias log(5 / nc / (640 / s)^2): about 5 objects per 640 px image."""
        for box, cls, s in zip(self.cv2, self.cv3, STRIDES, strict=True):
            nn.init.constant_(box[-1].bias, 2.0)
            nn.init.constant_(cls[-1].bias, math.log(5 / self.nc / (640 / s) ** 2))

    def forward(self, feats: list[torch.Tensor]) -> dict[str, torch.Tensor]:
        """Raw outputs: ``boxes`` (B, 4*reg_max, A) logits, ``scores`` (B, nc, A) logits,
        ``coeffs`` (B, nm, A), ``proto`` (B, nm, H/4, W/4), ``anchors`` (A, 2) grid units,
        ``strides`` (A, 1)."""
        b = feats[0].shape[0]
        boxes = torch.cat(
            [m(f).view(b, 4 * self.reg_max, -1) for m, f in zip(self.cv2, feats, strict=True)], 2
        )
        scores = torch.cat(
            [m(f).view(b, self.nc, -1) for m, f in zip(self.cv3, feats, strict=True)], 2
        )
        coeffs = torch.cat(
            [m(f).view(b, self.num_masks, -1) for m, f in zip(self.cv4, feats, strict=True)], 2
        )
        anchors, strides = make_anchors(feats)
        return {
            "boxes": boxes,
            "scores": scores,
            "coeffs": coeffs,
            "proto": self.proto(feats[0]),
            "anchors": anchors,
            "strides": strides,
        }

    def decode(self, raw: dict[str, torch.Tensor]) -> torch.Tensor:
        """Ultralytics' output0 (B, 4 + nc + nm, A): cx, cy, w, h px, sigmoid scores, coeffs."""
        dist = dfl_expectation(raw["boxes"], self.reg_max)
        anchors = raw["anchors"].transpose(0, 1).unsqueeze(0)
        strides = raw["strides"].transpose(0, 1).unsqueeze(0)
        boxes = dist2bbox(dist, anchors, xywh=True, dim=1) * strides
        return torch.cat((boxes, raw["scores"].sigmoid(), raw["coeffs"]), 1)
