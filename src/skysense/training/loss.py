"""YOLOv8-seg's training loss: CIoU box + DFL + BCE class + prototype mask loss.

Written from the format notes' section 4 (not copied). Where it differs from Ultralytics:

- Ground-truth masks are one binary mask per instance (Ultralytics' ``overlap_mask=False``
  mode) rather than one index map per image: clouds overlap, and an index map would hand the
  overlapped part to only one of them.
- The total is the gain-weighted sum of the four terms, *not* multiplied by the batch size
  (Ultralytics returns ``sum * batch`` to pair with its nominal batch of 64 and SGD); our
  default optimiser is AdamW, whose steps do not depend on the loss scale, and the logged
  values are then comparable between batch sizes.
- GT masks are brought to proto resolution on the training device (area averaging, then
  > 0.5, i.e. cv2's INTER_AREA) instead of with cv2 in the data loader. kornia's antialiased
  resize was tried first and cost more than the whole forward pass on the CPU; area
  averaging is exact for the integer factor 4 (photometric jitter does use kornia).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from skysense.training.assigner import Assignment, TaskAlignedAssigner
from skysense.training.boxes import bbox2dist, ciou
from skysense.training.config import LossConfig
from skysense.training.head import dfl_expectation, dist2bbox

LOSS_NAMES = ("box", "seg", "cls", "dfl")


def masks_to_proto(masks: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(B, M, H, W) 0/1 instance masks at input size -> (B, M, h, w) float 0/1 at proto size."""
    b, m, h, w = masks.shape
    if m == 0:
        return masks.new_zeros((b, 0, *size), dtype=torch.float32)
    if (h, w) == tuple(size):
        return masks.float()
    small = F.adaptive_avg_pool2d(masks.view(b * m, 1, h, w).float(), size)
    return (small > 0.5).float().view(b, m, *size)


def crop_mask(masks: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Zero (N, h, w) masks outside xyxy boxes (N, 4) given in the masks' pixels (x1 <= c < x2)."""
    _, h, w = masks.shape
    x1, y1, x2, y2 = boxes[:, :, None].unbind(1)
    cols = torch.arange(w, device=masks.device, dtype=boxes.dtype)[None, None, :]
    rows = torch.arange(h, device=masks.device, dtype=boxes.dtype)[None, :, None]
    return masks * (
        (cols >= x1[:, None]) & (cols < x2[:, None]) & (rows >= y1[:, None]) & (rows < y2[:, None])
    )


class SegmentationLoss:
    """The loss of a YOLOv8-seg head (see the module docstring for the differences).

    Args:
        nc: number of classes.
        reg_max: DFL bins per side.
        cfg: gains and assigner settings.
    """

    def __init__(self, nc: int, reg_max: int = 16, cfg: LossConfig | None = None) -> None:
        self.cfg = cfg or LossConfig()
        self.nc, self.reg_max = nc, reg_max
        self.assigner = TaskAlignedAssigner(nc, self.cfg.topk, self.cfg.alpha, self.cfg.beta)

    def __call__(
        self, raw: dict[str, torch.Tensor], targets: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Loss of one batch.

        Args:
            raw: the model's training output (``boxes``, ``scores``, ``coeffs``, ``proto``,
                ``anchors``, ``strides``).
            targets: ``boxes`` (B, M, 4) px xyxy, ``classes`` (B, M), ``valid`` (B, M) bool,
                ``masks`` (B, M, H, W) 0/1 at input size.

        Returns:
            The total (a scalar to backpropagate) and the detached weighted terms
            (box, seg, cls, dfl).
        """
        pd_dist = raw["boxes"].permute(0, 2, 1)  # (B, A, 4*reg_max)
        pd_scores = raw["scores"].permute(0, 2, 1)  # (B, A, nc)
        pd_coeffs = raw["coeffs"].permute(0, 2, 1)  # (B, A, nm)
        proto = raw["proto"]
        anchors, strides = raw["anchors"], raw["strides"]
        b = pd_scores.shape[0]
        pd_boxes = dist2bbox(
            dfl_expectation(raw["boxes"], self.reg_max).permute(0, 2, 1), anchors, xywh=False
        )

        gt_boxes, gt_valid = targets["boxes"].to(pd_scores.dtype), targets["valid"]
        asg = self.assigner(
            pd_scores.detach().sigmoid(),
            (pd_boxes.detach() * strides).to(gt_boxes.dtype),
            anchors * strides,
            targets["classes"],
            gt_boxes,
            gt_valid,
        )
        score_sum = asg.scores.sum().clamp(min=1.0)
        loss_cls = (
            F.binary_cross_entropy_with_logits(pd_scores, asg.scores, reduction="sum") / score_sum
        )

        zero = pd_scores.sum() * 0.0
        loss_box = loss_dfl = loss_seg = zero
        fg = asg.fg
        if fg.any():
            weight = asg.scores.sum(-1)[fg]
            tbox = asg.boxes / strides  # grid units
            iou = ciou(pd_boxes[fg], tbox[fg])
            loss_box = ((1.0 - iou) * weight).sum() / score_sum
            dist_t = bbox2dist(anchors.expand(b, -1, -1)[fg], tbox[fg], self.reg_max)
            loss_dfl = (
                self._dfl(pd_dist[fg].view(-1, self.reg_max), dist_t.reshape(-1))
                .view(-1, 4)
                .mean(-1)
                * weight
            ).sum() / score_sum
            loss_seg = self._mask_loss(fg, asg, pd_coeffs, proto, targets["masks"], gt_boxes)
        g = self.cfg
        terms = torch.stack(
            (loss_box * g.box, loss_seg * g.seg, loss_cls * g.cls, loss_dfl * g.dfl)
        )
        return terms.sum(), terms.detach()

    @staticmethod
    def _dfl(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Distribution focal loss: CE to the two bins around the target, weighted by nearness."""
        left = target.long()
        wl = left + 1 - target
        return F.cross_entropy(logits, left, reduction="none") * wl + F.cross_entropy(
            logits, left + 1, reduction="none"
        ) * (1 - wl)

    def _mask_loss(
        self,
        fg: torch.Tensor,
        asg: Assignment,
        coeffs: torch.Tensor,
        proto: torch.Tensor,
        gt_masks: torch.Tensor,
        gt_boxes: torch.Tensor,
    ) -> torch.Tensor:
        """Per-positive BCE of (coeffs @ protos) vs its GT mask, inside the GT box, / box area."""
        mh, mw = proto.shape[2:]
        masks = masks_to_proto(gt_masks, (mh, mw))
        in_h, in_w = gt_masks.shape[2:]
        scale = torch.tensor(
            [mw / in_w, mh / in_h, mw / in_w, mh / in_h], device=proto.device, dtype=proto.dtype
        )
        total = proto.sum() * 0.0
        for i in range(fg.shape[0]):
            f = fg[i]
            if not f.any():
                continue
            idx = asg.gt_index[i][f]
            target = masks[i, idx]  # (P, mh, mw)
            pred = torch.einsum("pn,nhw->phw", coeffs[i][f], proto[i])
            box = asg.boxes[i][f] * scale  # proto pixels
            area = ((box[:, 2] - box[:, 0]) * (box[:, 3] - box[:, 1])).clamp(min=1e-6) / (mw * mh)
            bce = F.binary_cross_entropy_with_logits(pred, target, reduction="none")
            total = total + (crop_mask(bce, box).mean(dim=(1, 2)) / area).sum()
        return total / fg.sum().clamp(min=1)
