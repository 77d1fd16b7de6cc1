"""Exponential moving average of the weights (YOLOv8's ModelEMA: decay ramped by updates)."""

from __future__ import annotations

import copy
import math

import torch
from torch import nn


def unwrap(model: nn.Module) -> nn.Module:
    """The module inside a DistributedDataParallel wrapper (or the model itself)."""
    return model.module if hasattr(model, "module") else model


class ModelEMA:
    """Keeps ``ema = d * ema + (1 - d) * model`` for every floating-point parameter and buffer.

    ``d = decay * (1 - exp(-updates / tau))`` ramps the decay up so the first steps follow the
    model closely (Ultralytics' ``ModelEMA``).

    Args:
        model: the model to follow (a DDP wrapper is unwrapped).
        decay: the asymptotic decay.
        tau: the ramp's time constant in updates.
        updates: updates already done (when resuming).
    """

    def __init__(
        self, model: nn.Module, decay: float = 0.9999, tau: float = 2000.0, updates: int = 0
    ) -> None:
        self.ema = copy.deepcopy(unwrap(model)).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.decay, self.tau, self.updates = decay, tau, updates

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        """One EMA step towards the model's current weights."""
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        msd = unwrap(model).state_dict()
        ema_f, model_f = [], []
        for k, v in self.ema.state_dict().items():
            if v.dtype.is_floating_point:
                ema_f.append(v)
                model_f.append(msd[k].detach())
            else:
                v.copy_(msd[k])
        torch._foreach_mul_(ema_f, d)
        torch._foreach_add_(ema_f, model_f, alpha=1 - d)
