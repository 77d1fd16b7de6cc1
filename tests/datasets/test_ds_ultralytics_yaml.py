"""A dataset yaml skysense writes trains in Ultralytics from any working directory.

``path: .`` (what skysense used to write) is resolved by Ultralytics against the working
directory, so training worked only from inside the dataset's folder. The yaml now has no
``path``, which both readers take as the yaml's own folder. Skipped without ``ultralytics``
(dev extra); one training step on a tiny toy dataset, offline.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import yaml

from skysense.datasets import make_toy_dataset, open_dataset


def test_written_yaml_has_no_cwd_relative_path(tmp_path: Path) -> None:
    root = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 64))
    data = yaml.safe_load((root / "dataset.yaml").read_text())
    assert "path" not in data or Path(data["path"]).is_absolute()
    assert len(open_dataset(root / "dataset.yaml", "train")) == 2  # skysense reads it too


class _OneStep(Exception):
    """Raised after the first optimiser step: the dataset was found and trained on."""


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is None,
                    reason="ultralytics not installed (pip install -e .[dev])")
def test_ultralytics_trains_one_step_from_another_folder(tmp_path: Path, monkeypatch) -> None:
    root = make_toy_dataset(tmp_path / "toy", 4, 2, size=(64, 64))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    from ultralytics import YOLO

    def stop(trainer) -> None:
        raise _OneStep

    model = YOLO("yolov8n-seg.yaml")
    model.add_callback("on_train_batch_end", stop)
    with pytest.raises(_OneStep):
        model.train(data=str(root / "dataset.yaml"), epochs=1, imgsz=64, batch=2, workers=0,
                    device="cpu", plots=False, val=False, amp=False, pretrained=False,
                    project=str(tmp_path / "runs"), name="one", exist_ok=True, verbose=False)
