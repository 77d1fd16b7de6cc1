"""Optimiser and learning-rate schedule: AdamW or SGD, linear warm-up, cosine or linear decay."""

from __future__ import annotations

import math

import torch
from torch import nn

from skysense.training.config import TrainConfig


def build_optimizer(model: nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """Conv/linear weights get weight decay; BN parameters and biases do not (as YOLOv8)."""
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        (decay if p.ndim > 1 and not name.endswith(".bias") else no_decay).append(p)
    groups = [
        {"params": decay, "weight_decay": cfg.weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(
            groups, lr=cfg.lr0, momentum=cfg.momentum, nesterov=True, foreach=True
        )
    return torch.optim.AdamW(groups, lr=cfg.lr0, betas=(cfg.momentum, 0.999), foreach=True)


def lr_factor(step: int, total: int, warmup: int, lrf: float, kind: str) -> float:
    """The lr multiplier at optimiser step ``step`` (0-based) of ``total``.

    Linear warm-up from 1/warmup to 1 over ``warmup`` steps, then ``cosine`` or ``linear``
    decay to ``lrf`` at the last step.
    """
    if step < warmup:
        return (step + 1) / warmup
    span = max(total - warmup, 1)
    p = min(max(step - warmup, 0) / span, 1.0)
    if kind == "linear":
        return 1.0 - p * (1.0 - lrf)
    return lrf + (1.0 - lrf) * 0.5 * (1.0 + math.cos(math.pi * p))


def build_scheduler(
    opt: torch.optim.Optimizer, cfg: TrainConfig, steps_per_epoch: int
) -> torch.optim.lr_scheduler.LambdaLR:
    """A per-step LambdaLR over the whole run (its state is saved in the checkpoints)."""
    total = max(cfg.epochs * steps_per_epoch, 1)
    warmup = min(
        max(round(cfg.warmup_epochs * steps_per_epoch), cfg.warmup_min_steps, 1), max(total // 2, 1)
    )
    return torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: lr_factor(s, total, warmup, cfg.lrf, cfg.schedule)
    )
