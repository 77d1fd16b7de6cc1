"""YOLOv8's task-aligned assigner (TOOD), written from the format notes' section 4.2.

For each ground-truth box, the ``topk`` anchors whose centres lie inside it and that have the
largest alignment ``t = score^alpha * CIoU^beta`` become positives; an anchor claimed by several
boxes keeps the one it overlaps most. Class targets are soft: one-hot times the alignment
normalised per box so that its best anchor gets that box's best IoU.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from skysense.training.boxes import ciou

EPS = 1e-9


@dataclass
class Assignment:
    """Targets per anchor (B, A, ...): ``fg`` (bool), ``gt_index`` into the image's boxes,
    ``boxes`` (px xyxy), ``scores`` (soft class targets, (B, A, nc))."""

    fg: torch.Tensor
    gt_index: torch.Tensor
    boxes: torch.Tensor
    scores: torch.Tensor


class TaskAlignedAssigner:
    """Task-aligned assignment with YOLOv8's settings (topk 10, alpha 0.5, beta 6.0).

    Args:
        nc: number of classes.
        topk: positives per ground-truth box.
        alpha: exponent of the class score.
        beta: exponent of the IoU.
        min_box: boxes smaller than this (px) are widened to it for the "centre inside" test,
            as Ultralytics 8.4 does with its second stride (16 px).
    """

    def __init__(
        self, nc: int, topk: int = 10, alpha: float = 0.5, beta: float = 6.0, min_box: float = 16.0
    ) -> None:
        self.nc, self.topk, self.alpha, self.beta, self.min_box = nc, topk, alpha, beta, min_box

    @torch.no_grad()
    def __call__(
        self,
        pd_scores: torch.Tensor,
        pd_boxes: torch.Tensor,
        anchors: torch.Tensor,
        gt_labels: torch.Tensor,
        gt_boxes: torch.Tensor,
        gt_valid: torch.Tensor,
    ) -> Assignment:
        """Assign.

        Args:
            pd_scores: (B, A, nc) predicted probabilities (after sigmoid).
            pd_boxes: (B, A, 4) predicted xyxy boxes in pixels.
            anchors: (A, 2) anchor centres in pixels.
            gt_labels: (B, M) int class ids (padded).
            gt_boxes: (B, M, 4) xyxy pixels (padded).
            gt_valid: (B, M) bool, False for padding.
        """
        b, a, _ = pd_scores.shape
        m = gt_boxes.shape[1]
        device = pd_scores.device
        if m == 0:
            return Assignment(
                torch.zeros(b, a, dtype=torch.bool, device=device),
                torch.zeros(b, a, dtype=torch.long, device=device),
                torch.zeros(b, a, 4, device=device),
                torch.zeros_like(pd_scores),
            )
        inside = self._centres_inside(anchors, gt_boxes) & gt_valid[..., None]  # (B, M, A)
        labels = gt_labels.long().clamp(0, self.nc - 1)
        score = pd_scores.permute(0, 2, 1).gather(1, labels[..., None].expand(b, m, a))  # (B, M, A)
        overlap = ciou(gt_boxes[:, :, None, :], pd_boxes[:, None, :, :]).clamp_(0)
        overlap = torch.where(inside, overlap, torch.zeros_like(overlap))
        align = score.pow(self.alpha) * overlap.pow(self.beta) * inside
        k = min(self.topk, a)
        top = align.topk(k, dim=-1).indices  # (B, M, k)
        in_topk = torch.zeros_like(align, dtype=torch.bool).scatter_(-1, top, True)
        pos = in_topk & inside  # (B, M, A)
        # An anchor positive for several boxes keeps the box it overlaps most.
        multi = pos.sum(1, keepdim=True) > 1
        if multi.any():
            best = (overlap * pos).argmax(1, keepdim=True)
            only_best = torch.zeros_like(pos).scatter_(1, best, True)
            pos = torch.where(multi, only_best & pos, pos)
        fg = pos.any(1)  # (B, A)
        gt_index = pos.float().argmax(1)  # (B, A)
        tb = gt_boxes.gather(1, gt_index[..., None].expand(b, a, 4))
        tl = labels.gather(1, gt_index)
        onehot = torch.nn.functional.one_hot(tl, self.nc).to(pd_scores.dtype) * fg[..., None]
        align = align * pos
        norm = (
            align * (overlap * pos).amax(-1, keepdim=True) / (align.amax(-1, keepdim=True) + EPS)
        ).amax(1)
        return Assignment(fg, gt_index, tb, onehot * norm[..., None])

    def _centres_inside(self, anchors: torch.Tensor, gt_boxes: torch.Tensor) -> torch.Tensor:
        centre = (gt_boxes[..., :2] + gt_boxes[..., 2:]) / 2
        half = ((gt_boxes[..., 2:] - gt_boxes[..., :2]).clamp(min=self.min_box)) / 2
        lo, hi = centre - half, centre + half  # (B, M, 2)
        p = anchors[None, None]  # (1, 1, A, 2)
        d = torch.cat((p - lo[:, :, None], hi[:, :, None] - p), -1)
        return d.amin(-1) > EPS
