"""Mixed precision: bfloat16 autocast really runs the network in bfloat16, and the loss it
gives is the float32 loss to within bfloat16's rounding (measured on the trained n model at
320 px: head outputs within 1-2 % of float32)."""

from __future__ import annotations

import pytest
import torch

from skysense.training.config import resolve_model_config
from skysense.training.loss import SegmentationLoss
from skysense.training.model import create_model
from skysense.training.precision import autocast, bf16_native, to_float32, use_amp

CPU = torch.device("cpu")


def test_settings_resolve() -> None:
    assert use_amp("off", CPU) is False
    assert use_amp("bf16", CPU) is True
    assert use_amp("auto", CPU) is bf16_native(CPU)


def _calibrated_model() -> torch.nn.Module:
    """The n model with BatchNorm statistics from random images, in eval mode: at random init
    and batch statistics of 2 small images, rounding differences are amplified without limit."""
    torch.manual_seed(0)
    model = create_model(resolve_model_config("n").for_data(nc=1, in_channels=3))
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.reset_running_stats()
            m.momentum = None
    with torch.no_grad():
        model.train()(torch.rand(8, 3, 96, 96))
    return model.eval()


def test_bf16_outputs_and_loss_match_float32() -> None:
    model = _calibrated_model()
    images = torch.rand(2, 3, 96, 96)
    masks = torch.zeros(2, 1, 96, 96, dtype=torch.uint8)
    masks[:, 0, 16:40, 8:48] = 1
    targets = {
        "boxes": torch.tensor([[[8.0, 16.0, 48.0, 40.0]]] * 2),
        "classes": torch.zeros(2, 1, dtype=torch.int64),
        "valid": torch.ones(2, 1, dtype=torch.bool),
        "masks": masks,
    }
    criterion = SegmentationLoss(1, 16)
    with torch.no_grad():
        ref = model(images)
        with autocast(True, CPU):
            raw = model(images)
        assert raw["proto"].dtype == torch.bfloat16  # the convolutions ran in bfloat16
        raw = to_float32(raw)
        assert all(v.dtype != torch.bfloat16 for v in raw.values())
        # class scores carry the loss's largest term; at random init the mask coefficients
        # sit near zero, where bfloat16's relative error is large and says nothing
        rel = float((raw["scores"] - ref["scores"]).norm() / ref["scores"].norm())
        assert rel < 0.05, rel
        assert float(criterion(raw, targets)[0]) == pytest.approx(
            float(criterion(ref, targets)[0]), rel=0.05
        )
        with autocast(False, CPU):
            assert model(images)["proto"].dtype == torch.float32
