"""A .pt that is not a skysense checkpoint is refused in one line, never with torch's advice
to load it with ``weights_only=False`` (which would run the file's code)."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from skysense.cli import main  # noqa: E402


def _refusal(weights: Path, tmp_path: Path, capsys) -> str:
    capsys.readouterr()
    assert main(["export", "--weights", str(weights), "--out", str(tmp_path / "m.onnx")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "weights_only" not in err, err
    assert str(weights) in err
    return err


def test_a_pickle_of_code_is_one_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "foreign.pt"
    torch.save({"args": argparse.Namespace(lr=0.1)}, path)
    assert "not a skysense checkpoint" in _refusal(path, tmp_path, capsys)


def test_a_corrupt_file_is_one_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "cut.pt"
    torch.save({"a": torch.zeros(100)}, path)
    path.write_bytes(path.read_bytes()[:200])
    assert "not a readable PyTorch checkpoint" in _refusal(path, tmp_path, capsys)


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is None,
                    reason="ultralytics not installed (pip install -e .[dev])")
def test_an_ultralytics_checkpoint_is_named_as_one(tmp_path: Path, capsys) -> None:
    from ultralytics import YOLO

    path = tmp_path / "yolov8n-seg.pt"
    torch.save({"model": YOLO("yolov8n-seg.yaml").model, "epoch": -1}, path)
    err = _refusal(path, tmp_path, capsys)
    assert "Ultralytics" in err and "yolo export format=onnx" in err
    capsys.readouterr()
    from skysense.datasets import make_toy_dataset

    data = make_toy_dataset(tmp_path / "toy", 1, 1, size=(64, 48))
    assert main(["eval", "--model", str(path), "--data", str(data)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Ultralytics" in err, err
