"""Assigner, box and DFL terms, and the loss as a whole (it can fit a fixed batch)."""

from __future__ import annotations

import math

import pytest
import torch
from torchvision.ops import complete_box_iou

from skysense.training.assigner import TaskAlignedAssigner
from skysense.training.boxes import ciou
from skysense.training.config import resolve_model_config
from skysense.training.loss import SegmentationLoss, crop_mask, masks_to_proto
from skysense.training.model import create_model


def test_ciou_matches_torchvision() -> None:
    g = torch.Generator().manual_seed(0)
    a = torch.rand(20, 4, generator=g) * 50
    b = torch.rand(30, 4, generator=g) * 50
    a[:, 2:] += a[:, :2] + 1
    b[:, 2:] += b[:, :2] + 1
    assert torch.allclose(ciou(a[:, None], b[None]), complete_box_iou(a, b), atol=1e-5)
    assert torch.isfinite(ciou(torch.zeros(4), b)).all()  # zero-size padding boxes


def _grid_anchors(size: int = 64, stride: int = 8) -> torch.Tensor:
    c = torch.arange(size // stride) * stride + stride / 2
    yy, xx = torch.meshgrid(c, c, indexing="ij")
    return torch.stack((xx, yy), -1).reshape(-1, 2).float()


def test_assigner_takes_topk_inside_each_box() -> None:
    anchors = _grid_anchors()  # 64 anchors, 8 px apart
    gt = torch.tensor([[[0.0, 0.0, 40.0, 40.0], [40.0, 40.0, 64.0, 64.0]]])
    pd_boxes = gt[:, :1].expand(1, 64, 4).clone()
    # scores rise with the anchor index, so the top 10 of box 0 are its 10 last inside anchors
    pd_scores = torch.linspace(0.1, 0.9, 64).view(1, 64, 1)
    asg = TaskAlignedAssigner(1, topk=10)(
        pd_scores,
        pd_boxes,
        anchors,
        torch.zeros(1, 2, dtype=torch.long),
        gt,
        torch.ones(1, 2, dtype=torch.bool),
    )
    inside0 = ((anchors[:, 0] < 40) & (anchors[:, 1] < 40)).nonzero().ravel()
    assert set(asg.fg[0].nonzero().ravel()[asg.gt_index[0][asg.fg[0]] == 0].tolist()) == set(
        inside0[-10:].tolist()
    )
    # soft targets: the best anchor of a box gets that box's best IoU (1.0 for box 0)
    assert asg.scores[0, asg.fg[0] & (asg.gt_index[0] == 0)].max().item() == pytest.approx(
        1.0, abs=1e-4
    )
    assert bool((asg.scores[0, ~asg.fg[0]] == 0).all())


def test_assigner_gives_a_shared_anchor_to_the_box_it_overlaps_most() -> None:
    anchors = _grid_anchors()
    gt = torch.tensor([[[0.0, 0.0, 40.0, 40.0], [16.0, 16.0, 64.0, 64.0]]])
    left = anchors[:, 0] < 32
    pd_boxes = torch.where(left[:, None], gt[0, 0], gt[0, 1])[None]  # left anchors predict box 0
    asg = TaskAlignedAssigner(1, topk=64)(
        torch.full((1, 64, 1), 0.5),
        pd_boxes,
        anchors,
        torch.zeros(1, 2, dtype=torch.long),
        gt,
        torch.ones(1, 2, dtype=torch.bool),
    )
    inside0 = (anchors[:, 0] < 40) & (anchors[:, 1] < 40)
    inside1 = (anchors[:, 0] > 16) & (anchors[:, 1] > 16)
    assert bool(asg.fg[0].eq(inside0 | inside1).all())
    both = inside0 & inside1
    assert bool((asg.gt_index[0][both & left] == 0).all()) and bool(
        (asg.gt_index[0][both & ~left] == 1).all()
    )
    assert (both & left).any() and (both & ~left).any()


def test_padding_boxes_get_no_anchor() -> None:
    anchors = _grid_anchors()
    gt = torch.tensor([[[8.0, 8.0, 32.0, 32.0], [0.0, 0.0, 0.0, 0.0]]])
    asg = TaskAlignedAssigner(1)(
        torch.full((1, 64, 1), 0.5),
        torch.rand(1, 64, 4) * 8 + torch.tensor([0, 0, 24, 24.0]),
        anchors,
        torch.zeros(1, 2, dtype=torch.long),
        gt,
        torch.tensor([[True, False]]),
    )
    assert bool((asg.gt_index[0][asg.fg[0]] == 0).all()) and asg.fg.sum() > 0


def test_dfl_is_lowest_at_the_target_split() -> None:
    target = torch.tensor([3.25])
    good = torch.full((1, 16), -20.0)
    good[0, 3], good[0, 4] = math.log(0.75), math.log(0.25)
    bad = torch.zeros(1, 16)
    dfl = SegmentationLoss._dfl
    # at p = (0.75, 0.25) the loss is the entropy of that split
    expected = -(0.75 * math.log(0.75) + 0.25 * math.log(0.25))
    assert dfl(good, target).item() == pytest.approx(expected, abs=1e-4)
    assert dfl(bad, target).item() > dfl(good, target).item()


def test_crop_and_proto_masks() -> None:
    m = torch.ones(1, 8, 8)
    c = crop_mask(m, torch.tensor([[2.0, 1.0, 5.0, 4.0]]))
    assert c.sum().item() == 9 and c[0, 1, 2] == 1 and c[0, 4, 2] == 0
    full = torch.zeros(1, 1, 32, 32, dtype=torch.uint8)
    full[0, 0, 8:24, 4:16] = 1
    small = masks_to_proto(full, (8, 8))
    assert small.shape == (1, 1, 8, 8) and small[0, 0, 2:6, 1:4].all() and small.sum() == 12


def test_loss_fits_a_fixed_batch() -> None:
    torch.manual_seed(0)
    model = create_model(resolve_model_config("n")).train()
    x = torch.rand(2, 3, 96, 96)
    masks = torch.zeros(2, 2, 96, 96, dtype=torch.uint8)
    masks[0, 0, 20:60, 30:90] = 1
    masks[1, 0, 40:90, 10:40] = 1
    masks[1, 1, 5:30, 60:95] = 1
    targets = {
        "boxes": torch.tensor(
            [[[30.0, 20, 90, 60], [0, 0, 0, 0]], [[10.0, 40, 40, 90], [60, 5, 95, 30]]]
        ),
        "classes": torch.zeros(2, 2, dtype=torch.long),
        "valid": torch.tensor([[True, False], [True, True]]),
        "masks": masks,
    }
    criterion = SegmentationLoss(1)
    opt = torch.optim.AdamW(model.parameters(), 2e-3)
    first = None
    for _ in range(12):
        loss, terms = criterion(model(x), targets)
        assert torch.isfinite(loss) and terms.shape == (4,)
        first = terms if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert (terms < first).all(), (first, terms)  # every term (box, seg, cls, dfl) fell
