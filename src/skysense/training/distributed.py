"""One code path for one process and for ``torchrun --nproc_per_node N`` (DDP).

torchrun sets ``RANK``, ``LOCAL_RANK``, ``WORLD_SIZE``, ``MASTER_ADDR`` and ``MASTER_PORT``;
when they are present the process group is created with gloo on the CPU and nccl on CUDA.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import torch
import torch.distributed as dist

from skysense.core.errors import SkysenseError


@dataclass(frozen=True)
class DistInfo:
    """This process's place in the job."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def main(self) -> bool:
        """True on the process that validates, writes files and shows progress."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        """True under torchrun with more than one process."""
        return self.world > 1


def setup_distributed(device: str | None = None) -> DistInfo:
    """Join the torchrun job if there is one (idempotent) and pick this process's device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    use_cuda = torch.cuda.is_available() if device is None else device.startswith("cuda")
    dev = torch.device(f"cuda:{local}") if use_cuda else torch.device("cpu")
    if use_cuda:
        torch.cuda.set_device(dev)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if use_cuda else "gloo", rank=rank, world_size=world)
    return DistInfo(rank, world, local, dev)


def barrier(info: DistInfo) -> None:
    """Wait for every process (no-op alone)."""
    if info.distributed:
        dist.barrier()


def any_true(flag: bool, info: DistInfo) -> bool:
    """True if ``flag`` is true on any process (used to stop all ranks on a NaN loss together)."""
    if not info.distributed:
        return flag
    t = torch.tensor([1.0 if flag else 0.0], device=info.device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item() > 0)


def weights_digest(module: torch.nn.Module) -> torch.Tensor:
    """(2,) float64: the sum and the sum of squares of every parameter, a cheap fingerprint
    of the weights (buffers such as BatchNorm's running statistics are left out: DDP
    broadcasts them from rank 0 at each forward, so after the last step they may differ)."""
    total = torch.zeros(2, dtype=torch.float64)
    with torch.no_grad():
        for p in module.parameters():
            q = p.detach().to("cpu", torch.float64)
            total += torch.stack([q.sum(), (q * q).sum()])
    return total


def check_in_sync(module: torch.nn.Module, info: DistInfo, epoch: int) -> None:
    """Raise unless every process holds the same weights (no-op alone).

    DDP keeps the ranks in step only while every gradient is all-reduced; a parameter outside
    the graph on one rank, or a rank that skipped a step, lets them drift apart silently, and
    rank 0's checkpoint would then be one of several models. One all_gather per epoch.
    """
    if not info.distributed:
        return
    mine = weights_digest(module).to(info.device)
    every = [torch.zeros_like(mine) for _ in range(info.world)]
    dist.all_gather(every, mine)
    if any(not torch.equal(d, every[0]) for d in every[1:]):
        sums = ", ".join(f"rank {r}: {d[0].item():.9g}" for r, d in enumerate(every))
        raise SkysenseError(f"the processes' weights differ after epoch {epoch + 1} ({sums})")


def broadcast_object(obj: object, info: DistInfo) -> object:
    """Rank 0's value of ``obj`` on every process."""
    if not info.distributed:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def cleanup(info: DistInfo) -> None:
    """Leave the process group (if this module created one)."""
    if info.distributed and dist.is_initialized():
        dist.destroy_process_group()
