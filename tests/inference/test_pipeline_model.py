"""``skysense run --model`` with an ONNX segmenter: the CI recipe's model with random weights,
exported as ``skysense export`` does. Until a trained CI model ships, this checks the model path
(the run uses the model's masks, timed per frame), not the estimate's quality."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from synthetic_clip import make_clip  # noqa: E402

from skysense.cli import main  # noqa: E402
from skysense.formats.run import read_iterations_csv  # noqa: E402
from skysense.inference import Segmenter  # noqa: E402

IMGSZ = 64


@pytest.fixture(scope="module")
def onnx_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from skysense.core.paths import REPO_CONFIGS
    from skysense.training.checkpoint import model_config_dict, save_checkpoint
    from skysense.training.config import load_train_config, resolve_model_config
    from skysense.training.model import create_model

    recipe = load_train_config(REPO_CONFIGS / "train" / "ci.yaml")
    cfg = resolve_model_config(recipe.model).for_data(nc=1, in_channels=3)
    with torch.random.fork_rng():
        torch.manual_seed(0)
        model = create_model(cfg).eval()
    root = tmp_path_factory.mktemp("model")
    save_checkpoint(
        root / "best.pt",
        {
            "model_config": model_config_dict(cfg),
            "model": model.state_dict(),
            "names": ["cloud"],
            "imgsz": IMGSZ,
            "channels": 3,
            "train_config": {"imgsz": IMGSZ, "model": "n"},
            "metrics": {},
        },
    )
    assert main(["export", "--weights", str(root / "best.pt"), "--out", str(root / "m.onnx")]) == 0
    return root / "m.onnx"


def test_run_with_an_onnx_model_uses_its_masks(onnx_model: Path, tmp_path: Path) -> None:
    clip = make_clip(tmp_path / "c", frames=8, size=(320, 240))
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "--clip",
                str(clip),
                "--model",
                str(onnx_model),
                "--baseline-m",
                "50",
                "--out",
                str(out),
                "--no-report",
            ]
        )
        == 0
    )
    rows = read_iterations_csv(out / "iterations.csv")
    m = json.loads((out / "metrics.json").read_text())
    assert m["sample_frames"] == len(rows) >= 2 and m["frames_skipped"] == 0
    assert all(r["segment_ms"] > 0 for r in rows)
    # the segmented pixels of the first sample frame are the model's own mask
    seg = Segmenter(onnx_model)
    first = cv2.imread(str(clip / "frames" / "000000.png"))
    assert rows[0]["segmented_px"] == int(np.asarray(seg(first).cloud_mask).sum())
