"""The torch predictor refuses NaN model outputs as the ONNX runtime does.

NaN scores fail every threshold, so a checkpoint whose weights went NaN would report "no
clouds"; ``eval --model x.pt`` must fail the way ``eval --model x.onnx`` does.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from skysense.core.errors import ModelFormatError
from skysense.training.checkpoint import save_checkpoint
from skysense.training.config import resolve_model_config
from skysense.training.model import create_model
from skysense.training.predict import TorchSegmenter, check_finite


def test_check_finite_names_the_output_and_counts_the_bad_values(tmp_path: Path) -> None:
    det, protos = torch.zeros(1, 37, 84), torch.zeros(1, 32, 16, 16)
    check_finite(det, protos, tmp_path / "m.pt")  # finite: nothing to say
    protos[0, 0, 0, :3] = torch.tensor([float("nan"), float("inf"), -float("inf")])
    with pytest.raises(ModelFormatError) as err:
        check_finite(det, protos, tmp_path / "m.pt")
    assert err.value.message == (
        f"model returned NaN or infinite values in output1 (3 of {protos.numel()}): its weights "
        "are broken (a diverged training?); refusing to report no clouds")
    assert str(err.value).startswith(str(tmp_path / "m.pt")) and "\n" not in str(err.value)


def test_a_nan_checkpoint_is_refused_with_the_onnx_runtimes_words(tmp_path: Path) -> None:
    cfg = resolve_model_config("n").for_data(1, 3)
    model = create_model(cfg).eval()
    state = {k: v.fill_(float("nan")) if v.is_floating_point() else v
             for k, v in model.state_dict().items()}
    path = save_checkpoint(tmp_path / "nan.pt", {"model_config": dataclasses.asdict(cfg),
                                                "model": state, "names": ["cloud"], "imgsz": 64})
    image = np.full((48, 64, 3), 120, np.uint8)
    with pytest.raises(ModelFormatError) as err:
        TorchSegmenter(path)(image)
    assert err.value.path == path
    assert err.value.message.startswith("model returned NaN or infinite values in output0")
    pytest.importorskip("onnx")  # the ONNX runtime's words for the same outputs
    from skysense.export.fixed_model import write_fixed_output_model
    from skysense.inference import Segmenter

    onnx_path = write_fixed_output_model(
        tmp_path / "nan.onnx", np.full((4 + 1 + 32, 84), np.nan, np.float32),
        np.zeros((32, 16, 16), np.float32),
        metadata={"names": {0: "cloud"}, "task": "segment", "stride": 32, "imgsz": [64, 64]})
    with pytest.raises(ModelFormatError) as onnx_err:
        Segmenter(onnx_path)(image)
    assert err.value.message == onnx_err.value.message
