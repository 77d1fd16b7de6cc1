"""Two processes with DistributedDataParallel (gloo, CPU), started as the guide starts them.

docs/training.md's ``torchrun --nproc_per_node 2 -m skysense.cli train ...`` line runs here
(tests/test_readme.py leaves it to this file), on a grayscale toy dataset: both ranks must
train in step (the trainer compares the ranks' weights after every epoch and stops with an
error if they differ), each rank must see half the images, rank 0 writes the checkpoint,
and the checkpoint's 1-channel model segments a grayscale image.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from skysense.core.errors import SkysenseError
from skysense.core.paths import REPO_CONFIGS
from skysense.datasets import open_dataset
from skysense.datasets.toy import make_toy_dataset
from skysense.training import distributed as dd
from skysense.training.checkpoint import load_checkpoint
from skysense.training.predict import TorchSegmenter

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "training.md"


def guide_torchrun_line() -> str:
    """The guide's torchrun command line (its one line that starts with ``torchrun``)."""
    lines = [ln.strip() for ln in GUIDE.read_text(encoding="utf-8").splitlines()
             if ln.strip().startswith("torchrun ")]
    assert len(lines) == 1, lines
    return lines[0]


def test_two_processes_started_by_torchrun_train_in_step(tmp_path: Path) -> None:
    # 32 training images over 2 ranks with ci.yaml's batch 8: 2 steps per rank (alone: 4)
    data = tmp_path / "toy"
    make_toy_dataset(data, 32, 4, size=(96, 64), channels=1, seed=1)
    out = tmp_path / "run"
    line = guide_torchrun_line()
    line = re.sub(r"--data \S+", f"--data {data}", line)
    line = re.sub(r"--out \S+", f"--out {out}", line)
    line = line.replace("configs/", f"{REPO_CONFIGS.as_posix()}/") + " --epochs 1"
    torchrun = Path(sys.executable).with_name("torchrun")
    done = subprocess.run([str(torchrun), *line.split()[1:]], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    ckpt = load_checkpoint(out / "last.pt")
    assert ckpt["epoch"] == 1 and ckpt["channels"] == 1
    assert ckpt["scheduler"]["last_epoch"] == 2
    sample = open_dataset(data, "val")[0]
    assert sample.image.ndim == 2
    seg = TorchSegmenter(out / "last.pt", conf=0.001)(sample.image)
    assert seg.masks.shape[1:] == sample.image.shape


def test_the_weights_fingerprint_sees_one_changed_weight() -> None:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Conv2d(1, 4, 3), torch.nn.BatchNorm2d(4))
    before = dd.weights_digest(net)
    assert before.dtype == torch.float64 and before.shape == (2,)
    net[1].running_mean += 1.0  # buffers are not weights
    assert torch.equal(dd.weights_digest(net), before)
    with torch.no_grad():
        net[0].weight[0, 0, 0, 0] += 1e-6
    assert not torch.equal(dd.weights_digest(net), before)


def test_ranks_that_differ_stop_the_training(monkeypatch: pytest.MonkeyPatch) -> None:
    """The comparison itself, with a fake two-rank all_gather whose rank 1 is one weight off."""
    net = torch.nn.Linear(3, 2)
    info = dd.DistInfo(rank=0, world=2)

    def gather(into: list[torch.Tensor], mine: torch.Tensor) -> None:
        into[0].copy_(mine)
        into[1].copy_(mine + torch.tensor([1e-7, 0.0], dtype=torch.float64))

    monkeypatch.setattr(dd.dist, "all_gather", gather)
    with pytest.raises(SkysenseError, match="weights differ after epoch 3"):
        dd.check_in_sync(net, info, 2)
    monkeypatch.setattr(dd.dist, "all_gather", lambda into, mine: [t.copy_(mine) for t in into])
    dd.check_in_sync(net, info, 2)  # the same weights everywhere: no error
    dd.check_in_sync(net, dd.DistInfo(), 0)  # alone: nothing to compare
