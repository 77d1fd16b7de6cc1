"""Tiny toy datasets for the training tests (made once per test process)."""

from __future__ import annotations

from pathlib import Path

import pytest

from skysense.datasets.toy import make_toy_dataset


@pytest.fixture(scope="session")
def toy_rgb(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """16 training and 8 validation 128x96 BGR images."""
    root = tmp_path_factory.mktemp("toy_rgb")
    make_toy_dataset(root, 16, 8, size=(128, 96), channels=3, seed=0)
    return root


@pytest.fixture(scope="session")
def toy_gray(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """8 training and 4 validation 96x64 grayscale images."""
    root = tmp_path_factory.mktemp("toy_gray")
    make_toy_dataset(root, 8, 4, size=(96, 64), channels=1, seed=1)
    return root


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One intra-op thread per test process: ``make test`` runs two processes on two cores,
    and oversubscribed torch threads are several times slower than one."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
