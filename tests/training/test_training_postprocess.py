"""Decoding in torch: NMS rules and masks mapped through the letterbox to the original image."""

from __future__ import annotations

import numpy as np
import torch

from skysense.formats.model import letterbox_params
from skysense.training.postprocess import assemble_masks, non_max_suppression, to_segmentation


def _rows(boxes_xywh: list[list[float]], scores: list[float], nc: int = 1) -> torch.Tensor:
    a = len(boxes_xywh)
    out = torch.zeros(1, 4 + nc + 32, a)
    out[0, :4] = torch.tensor(boxes_xywh).T
    out[0, 4] = torch.tensor(scores)
    out[0, 4 + nc :] = torch.arange(a, dtype=torch.float32)  # coefficients tag the anchor
    return out


def test_nms_keeps_the_best_of_overlapping_boxes_and_filters_by_conf() -> None:
    out0 = _rows(
        [[50, 50, 40, 40], [52, 50, 40, 40], [150, 50, 40, 40], [150, 150, 40, 40]],
        [0.9, 0.8, 0.6, 0.25],
    )
    (det,) = non_max_suppression(out0, nc=1, conf=0.25, iou=0.7)
    assert det[:, 4].tolist() == [
        np.float32(0.9),
        np.float32(0.6),
    ]  # 0.8 overlaps 0.9; 0.25 is not > 0.25
    assert det[0, :4].tolist() == [30, 30, 70, 70] and det[:, 6].tolist() == [0, 2]
    (det,) = non_max_suppression(out0, nc=1, conf=0.1, iou=0.7, max_det=1)
    assert len(det) == 1


def test_class_aware_nms_keeps_overlapping_boxes_of_different_classes() -> None:
    out0 = _rows([[50, 50, 40, 40], [50, 50, 40, 40]], [0.0, 0.0], nc=2)
    out0[0, 4] = torch.tensor([0.9, 0.0])
    out0[0, 5] = torch.tensor([0.0, 0.8])
    (det,) = non_max_suppression(out0, nc=2, conf=0.25, iou=0.5)
    assert sorted(det[:, 5].tolist()) == [0, 1]


def test_masks_map_back_through_the_letterbox() -> None:
    # a 200x100 (w x h) image letterboxed into 128x128: gain 0.64, content 128x64 at top 32
    box = letterbox_params((100, 200), (128, 128))
    assert (box.top, box.left, box.new_shape) == (32, 0, (64, 128))
    proto = torch.full((32, 32, 32), -10.0)
    # in proto pixels (input / 4) the content spans rows 8..24; mark content rows 12..20, cols 8..24
    proto[0, 12:20, 8:24] = 10.0
    coeffs = torch.zeros(1, 32)
    coeffs[0, 0] = 1.0
    masks = assemble_masks(coeffs, proto, torch.tensor([[0.0, 0.0, 200.0, 100.0]]), box)
    assert masks.shape == (1, 100, 200)
    # content rows 12..20 of 8..24 -> image rows 25..75; cols 8..24 of 0..32 -> image cols 50..150
    ys, xs = np.nonzero(masks[0].numpy())
    assert abs(ys.min() - 25) <= 1 and abs(ys.max() - 74) <= 1
    assert abs(xs.min() - 50) <= 1 and abs(xs.max() - 149) <= 1
    # the final crop with an original-space box
    cropped = assemble_masks(coeffs, proto, torch.tensor([[0.0, 0.0, 100.0, 100.0]]), box)
    assert cropped[0, :, 100:].sum() == 0 and cropped[0].sum() > 0


def test_to_segmentation_drops_empty_masks_and_scales_boxes() -> None:
    box = letterbox_params((100, 200), (128, 128))
    proto = torch.full((32, 32, 32), -10.0)
    proto[0, 12:20, 8:24] = 10.0
    det = torch.zeros(2, 6 + 32)
    det[:, :4] = torch.tensor([[32.0, 48, 96, 80], [0, 32, 10, 40]])  # input pixels
    det[:, 4] = torch.tensor([0.9, 0.5])
    det[0, 6] = 1.0  # only the first has a non-empty mask
    seg = to_segmentation(det, proto, box, nc=1)
    assert len(seg) == 1 and seg.masks.shape == (1, 100, 200)
    np.testing.assert_allclose(seg.boxes[0], [50, 25, 150, 75], atol=1e-4)
