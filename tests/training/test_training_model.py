"""The network: shapes, export layout (Ultralytics' output0/output1), sizes, bad input."""

from __future__ import annotations

import pytest
import torch

from skysense.core.errors import ConfigError, ShapeError
from skysense.training.config import ModelConfig, resolve_model_config
from skysense.training.head import dfl_expectation, make_anchors
from skysense.training.model import count_parameters, create_model


@pytest.fixture(scope="module")
def model_n() -> torch.nn.Module:
    torch.manual_seed(0)
    return create_model(resolve_model_config("n").for_data(nc=2, in_channels=3)).eval()


def test_n_is_small_and_s_is_bigger() -> None:
    n = count_parameters(create_model(resolve_model_config("n")))
    s = count_parameters(create_model(resolve_model_config("s")))
    assert n <= 3_000_000
    assert s > 2 * n


@pytest.mark.parametrize("channels", [1, 3])
def test_training_outputs(channels: int) -> None:
    m = create_model(resolve_model_config("n").for_data(1, channels)).train()
    raw = m(torch.rand(2, channels, 64, 96))
    a = 8 * 12 + 4 * 6 + 2 * 3
    assert raw["boxes"].shape == (2, 64, a)
    assert raw["scores"].shape == (2, 1, a)
    assert raw["coeffs"].shape == (2, 32, a)
    assert raw["proto"].shape == (2, 32, 16, 24)


def test_export_layout_matches_ultralytics(model_n: torch.nn.Module) -> None:
    x = torch.rand(1, 3, 64, 96)
    with torch.no_grad():
        raw = model_n(x)
        model_n.export = True
        try:
            out0, out1 = model_n(x)
        finally:
            model_n.export = False
    a = 8 * 12 + 4 * 6 + 2 * 3
    assert out0.shape == (1, 4 + 2 + 32, a) and out1.shape == (1, 32, 16, 24)
    # anchors: stride 8 grid first, x fastest, centres at +0.5 cell
    anchors, strides = make_anchors(
        [torch.zeros(1, 1, 8, 12), torch.zeros(1, 1, 4, 6), torch.zeros(1, 1, 2, 3)]
    )
    assert anchors[:3].tolist() == [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5]]
    assert anchors[12].tolist() == [0.5, 1.5]
    assert strides[95].item() == 8 and strides[96].item() == 16 and strides[-1].item() == 32
    # box of anchor k: DFL distances (l, t, r, b) around its centre, times its stride, as cx cy w h
    k = 97  # second anchor of the stride-16 level: centre (1.5, 0.5) cells = (24, 8) px
    d = dfl_expectation(raw["boxes"], 16)[0, :, k]
    cx = (1.5 + (d[2] - d[0]) / 2) * 16
    cy = (0.5 + (d[3] - d[1]) / 2) * 16
    assert torch.allclose(
        out0[0, :4, k], torch.stack([cx, cy, (d[0] + d[2]) * 16, (d[1] + d[3]) * 16]), atol=1e-4
    )
    assert torch.allclose(out0[0, 4:6], raw["scores"][0].sigmoid(), atol=1e-6)
    assert torch.equal(out0[0, 6:], raw["coeffs"][0])
    assert torch.equal(out1, raw["proto"])


def test_bad_input_size_is_named(model_n: torch.nn.Module) -> None:
    with pytest.raises(ShapeError, match="multiple of 32"):
        model_n(torch.rand(1, 3, 60, 96))
    with pytest.raises(ShapeError):
        model_n(torch.rand(1, 1, 64, 64))


def test_unknown_arch_and_encoder_are_refused() -> None:
    with pytest.raises(ConfigError, match="yoloseg"):
        create_model(ModelConfig(arch="unet"))
    with pytest.raises(ConfigError, match="unknown model 'xl'"):
        resolve_model_config("xl")
