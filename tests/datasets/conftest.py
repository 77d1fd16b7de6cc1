"""Fixture datasets for the dataset-toolkit tests, built in tmp_path (nothing downloaded)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from skysense.datasets.toy import make_toy_dataset


@pytest.fixture(scope="session")
def _toy_template(tmp_path_factory) -> Path:
    return make_toy_dataset(tmp_path_factory.mktemp("tpl") / "toy", 6, 3, size=(96, 72), seed=7)


@pytest.fixture(scope="session")
def _toy_gray_template(tmp_path_factory) -> Path:
    return make_toy_dataset(
        tmp_path_factory.mktemp("tplg") / "toy", 6, 3, size=(96, 72), channels=1, seed=8
    )


@pytest.fixture
def toy(_toy_template, tmp_path) -> Path:
    """A fresh, writable colour toy dataset (MLAD-C layout with dataset.yaml)."""
    return Path(shutil.copytree(_toy_template, tmp_path / "toy"))


@pytest.fixture
def toy_gray(_toy_gray_template, tmp_path) -> Path:
    """A fresh, writable grayscale toy dataset."""
    return Path(shutil.copytree(_toy_gray_template, tmp_path / "toy_gray"))


def iou(a, b) -> float:
    """Intersection over union of two boolean masks (1 when both are empty)."""
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0
