"""Two processes with DistributedDataParallel (gloo, CPU) on a grayscale toy dataset.

The same ``train()`` runs in both ranks, as under ``torchrun --nproc_per_node 2``; afterwards
both ranks hold identical weights, rank 0 wrote the checkpoint, and the checkpoint's
1-channel model segments a grayscale image.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import torch
import torch.multiprocessing as mp

from skysense.datasets import open_dataset
from skysense.training.checkpoint import load_checkpoint
from skysense.training.config import load_train_config
from skysense.training.predict import TorchSegmenter

CI = Path(__file__).resolve().parents[2] / "configs" / "train" / "ci.yaml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(rank: int, world: int, port: int, data: str, out: str) -> None:
    os.environ.update(
        {
            "RANK": str(rank),
            "LOCAL_RANK": str(rank),
            "WORLD_SIZE": str(world),
            "MASTER_ADDR": "127.0.0.1",
            "MASTER_PORT": str(port),
        }
    )
    torch.set_num_threads(1)
    from skysense.training import distributed
    from skysense.training.trainer import train

    cfg = load_train_config(CI, overrides={"epochs": 2, "batch": 2, "plot_samples": 2})
    result = train(cfg, data=data, out=out, show_progress=False)
    torch.save(
        {k: v.detach().clone() for k, v in result.model.state_dict().items()},
        Path(out) / f"rank{rank}.pt",
    )
    distributed.cleanup(distributed.setup_distributed())


def test_two_processes_train_in_sync(toy_gray: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    mp.spawn(_worker, args=(2, _free_port(), str(toy_gray), str(out)), nprocs=2, join=True)
    w0 = torch.load(out / "rank0.pt", weights_only=True)
    w1 = torch.load(out / "rank1.pt", weights_only=True)
    ckpt = load_checkpoint(out / "last.pt")
    assert ckpt["epoch"] == 2 and ckpt["channels"] == 1
    for k, v in w0.items():
        if v.dtype.is_floating_point and "running" not in k:
            assert torch.equal(v, w1[k]), f"ranks disagree on {k}"
            assert torch.equal(v, ckpt["model"][k])
    # 8 training images over 2 ranks with batch 2: 2 steps per rank and epoch
    assert ckpt["scheduler"]["last_epoch"] == 4
    sample = open_dataset(toy_gray, "val")[0]
    assert sample.image.ndim == 2
    seg = TorchSegmenter(out / "last.pt", conf=0.001)(sample.image)
    assert seg.masks.shape[1:] == sample.image.shape
