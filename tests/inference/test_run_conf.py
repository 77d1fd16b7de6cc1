"""``skysense run``: the shipped model by default, and ``--conf`` reaching the segmenter.

The clip is test_pipeline_synthetic.py's, cut to four 320x240 frames. The fixed-output model
(skysense.export.fixed_model) returns one cloud scoring 0.9 whatever the frame shows, so the
segmented pixels of its sample frames say exactly whether the threshold let it through.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_clip import make_clip

from skysense.cli import main
from skysense.core.paths import SHIPPED_MODEL
from skysense.formats.run import read_iterations_csv
from skysense.inference import Segmenter

pytest.importorskip("onnx")
from skysense.export.fixed_model import write_fixed_output_model


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_clip(tmp_path_factory.mktemp("clip") / "c", frames=4, size=(320, 240))


@pytest.fixture(scope="module")
def fixed_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rows = np.zeros((4 + 1 + 32, 84), np.float32)
    rows[:5, 0] = [20, 20, 16, 16, 0.9]  # input box 12..28 -> image x 60..140, y 20..100
    rows[5, 0] = 1.0
    protos = np.zeros((32, 16, 16), np.float32)
    protos[0] = 1.0
    return write_fixed_output_model(tmp_path_factory.mktemp("m") / "fixed.onnx", rows, protos,
                                    input_shape=(1, 3, 64, 64),
                                    metadata={"names": {0: "cloud"}, "task": "segment"})


def _run(clip: Path, out: Path, *args: str) -> list[dict]:
    assert main(["run", "--clip", str(clip), *args, "--out", str(out), "--no-report"]) == 0
    return read_iterations_csv(out / "iterations.csv")


def test_run_conf_reaches_the_segmenter(clip, fixed_model, tmp_path, capsys) -> None:
    default = _run(clip, tmp_path / "default", "--model", str(fixed_model))
    assert "conf 0.25 (default; the model has no conf)" in capsys.readouterr().err
    strict = _run(clip, tmp_path / "strict", "--model", str(fixed_model), "--conf", "0.95")
    assert "conf 0.95 (given)" in capsys.readouterr().err
    assert default and all(r["segmented_px"] == 80 * 80 for r in default)
    assert len(strict) == len(default) and all(r["segmented_px"] == 0 for r in strict)


def test_run_without_model_uses_the_shipped_one(clip, tmp_path, capsys) -> None:
    rows = _run(clip, tmp_path / "shipped", "--max-frames", "1")
    err = capsys.readouterr().err
    assert f"model: {SHIPPED_MODEL} (shipped)" in err
    first = cv2.imread(str(clip / "frames" / "000000.png"))
    want = int(Segmenter(SHIPPED_MODEL)(first).cloud_mask.sum())
    assert rows[0]["segmented_px"] == want > 0


def test_conf_without_a_model_is_a_usage_error(clip, tmp_path, capsys) -> None:
    for args in (["--mask-source", "truth"], ["--model", "classical"]):
        assert main(["run", "--clip", str(clip), *args, "--conf", "0.5",
                     "--out", str(tmp_path / "r")]) == 2
        assert "--conf applies to an ONNX model" in capsys.readouterr().err
    assert main(["run", "--clip", str(clip), "--conf", "1.5", "--out", str(tmp_path / "r")]) == 2
