"""`skysense train --config configs/train/ci.yaml` end to end, and the refusals around it."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

from skysense.cli import main
from skysense.core.errors import ConfigError, DataError
from skysense.datasets import open_dataset
from skysense.formats.segmentation import Segmentation
from skysense.training.checkpoint import load_checkpoint
from skysense.training.config import load_train_config
from skysense.training.predict import TorchSegmenter
from skysense.training.trainer import train

REPO = Path(__file__).resolve().parents[2]
CI = REPO / "configs" / "train" / "ci.yaml"


@pytest.fixture(scope="module")
def ci_run(toy_rgb: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ci") / "run"
    assert main(["train", "--config", str(CI), "--data", str(toy_rgb), "--out", str(out)]) == 0
    return out


def test_ci_recipe_trains_and_its_loss_falls(ci_run: Path) -> None:
    with open(ci_run / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == load_train_config(CI).epochs
    total = [sum(float(r[f"train/{k}_loss"]) for k in ("box", "seg", "cls", "dfl")) for r in rows]
    assert total[-1] < 0.6 * total[0], total
    for name in (
        "last.pt",
        "best.pt",
        "config.yaml",
        "plots/results.png",
        "plots/pr_curve.png",
        "plots/val_predictions.png",
    ):
        assert (ci_run / name).is_file(), name
    ckpt = load_checkpoint(ci_run / "last.pt")
    assert ckpt["epoch"] == len(rows) and ckpt["imgsz"] == 128 and ckpt["names"] == ["cloud"]
    assert {"model", "ema", "optimizer", "scheduler", "rng", "metrics", "model_config"} <= set(ckpt)
    assert not list(ci_run.glob(".*"))  # no file left half-written beside its target


def test_torch_segmenter_returns_segmentations_in_image_pixels(ci_run: Path, toy_rgb: Path) -> None:
    sample = open_dataset(toy_rgb, "val")[0]
    seg = TorchSegmenter(ci_run / "best.pt", conf=0.01)(sample.image)
    assert isinstance(seg, Segmentation)
    assert seg.masks.shape[1:] == sample.image.shape[:2] and seg.masks.dtype == bool
    assert seg.boxes.shape == (len(seg), 4) and np.all(np.diff(seg.scores) <= 0)
    assert np.all(seg.boxes[:, 2] <= sample.width) and np.all(seg.boxes[:, 3] <= sample.height)


def test_a_used_run_folder_is_not_overwritten(ci_run: Path, toy_rgb: Path) -> None:
    before = (ci_run / "last.pt").stat().st_mtime_ns
    with pytest.raises(ConfigError, match="--resume"):
        train(load_train_config(CI), data=toy_rgb, out=ci_run)
    assert (ci_run / "last.pt").stat().st_mtime_ns == before


def test_resume_with_another_model_config_is_refused(
    ci_run: Path, toy_rgb: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    shutil.copytree(ci_run, run)
    cfg = load_train_config(CI, overrides={"model": "s", "epochs": 6})
    with pytest.raises(ConfigError, match=r"another model config.*encoder"):
        train(cfg, data=toy_rgb, out=run, resume=True)


def test_unknown_config_key_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(CI.read_text() + "learning_rate: 0.1\n")
    with pytest.raises(ConfigError, match=r"learning_rate"):
        load_train_config(bad)
    assert main(["train", "--config", str(bad), "--data", str(tmp_path)]) == 1


def test_a_dataset_failing_its_check_is_refused(toy_rgb: Path, tmp_path: Path) -> None:
    data = tmp_path / "broken"
    shutil.copytree(toy_rgb, data)
    label = sorted((data / "train" / "labels").glob("*.txt"))[0]
    label.write_text("0 0.1 0.1 0.5\n")  # an odd coordinate count
    with pytest.raises(DataError, match=label.name):
        train(load_train_config(CI), data=data, out=tmp_path / "run")
    assert not (tmp_path / "run" / "last.pt").exists()
