"""The training loop: one code path for one process and for torchrun/DDP.

Each epoch: shuffle with (seed, epoch), augment each sample with (seed, epoch, index), jitter
each batch on the device with (seed, epoch, step, rank), step the optimiser and the per-step
schedule, update the EMA; then (main process) validate the EMA model, write ``last.pt`` (and
``best.pt`` when the fitness improved) atomically and rewrite ``results.csv`` from the history
stored in the checkpoint. Everything that decides the next epoch is in the checkpoint, so
``resume`` continues exactly.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel as DDP
from torch.utils.data import DataLoader, DistributedSampler

from skysense.core.config import dump_config, to_plain
from skysense.core.errors import ConfigError, SkysenseError
from skysense.core.progress import progress_bar
from skysense.training import distributed as dd
from skysense.training.checkpoint import (
    check_same_model,
    checkpoint_model_config,
    load_checkpoint,
    model_config_dict,
    save_checkpoint,
)
from skysense.training.config import ModelConfig, TrainConfig, augment_config, resolve_model_config
from skysense.training.data import TrainDataset, collate
from skysense.training.ema import ModelEMA, unwrap
from skysense.training.jitter import photometric_jitter
from skysense.training.loss import LOSS_NAMES, SegmentationLoss
from skysense.training.model import create_model
from skysense.training.precision import autocast, to_float32, use_amp
from skysense.training.rundata import TrainingData, open_training_data
from skysense.training.runfiles import write_plots, write_results_csv
from skysense.training.schedule import build_optimizer, build_scheduler
from skysense.training.validate import validate

METRIC_COLUMNS = (
    "precision",
    "recall",
    "mAP50",
    "mAP50_95",
    "box_mAP50",
    "box_mAP50_95",
    "pixel_iou",
    "pixel_f1",
)


class TrainingDiverged(SkysenseError):
    """The loss became NaN or infinite; training stopped and the last good checkpoint was kept."""


@dataclass
class TrainResult:
    """What a run produced."""

    run_dir: Path
    last: Path
    best: Path
    history: list[dict[str, float]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    model: torch.nn.Module | None = None  # the trained network (not the EMA), unwrapped


@dataclass
class _Session:
    """Everything one run holds between epochs."""

    cfg: TrainConfig
    info: dd.DistInfo
    run: Path
    data: TrainingData
    model_cfg: ModelConfig
    model: torch.nn.Module
    net: torch.nn.Module
    ema: ModelEMA
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    criterion: SegmentationLoss
    dataset: TrainDataset
    sampler: DistributedSampler
    loader: DataLoader
    steps: int
    amp: bool = False
    start_epoch: int = 0
    best_fitness: float = -1.0
    history: list[dict[str, float]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    #: where the initial weights came from ({"source": "random"} or the package's provenance)
    init_weights: dict[str, Any] = field(default_factory=lambda: {"source": "random"})


def fitness(metrics: dict[str, Any]) -> float:
    """Model selection score: 0.1 * mask mAP50 + 0.9 * mask mAP50-95 (YOLOv5/v8's weights)."""
    return 0.1 * float(metrics.get("mAP50", 0.0)) + 0.9 * float(metrics.get("mAP50_95", 0.0))


def seeded_generator(*values: int) -> torch.Generator:
    """A CPU torch.Generator seeded from a tuple of ints (numpy's SeedSequence mixes them)."""
    state = np.random.SeedSequence([int(v) for v in values]).generate_state(1, np.uint64)[0]
    return torch.Generator().manual_seed(int(state) & (2**63 - 1))


def train(
    cfg: TrainConfig,
    *,
    data: str | Path | None = None,
    out: str | Path | None = None,
    epochs: int | None = None,
    resume: bool = False,
    show_progress: bool = True,
    stop_after_epochs: int | None = None,
) -> TrainResult:
    """Train a segmenter.

    Args:
        cfg: the recipe.
        data: dataset folder or yaml (default ``cfg.data``).
        out: run folder (default ``cfg.out``).
        epochs: override ``cfg.epochs`` (on resume this changes the schedule's length).
        resume: continue the run in ``out`` from its ``last.pt``.
        show_progress: a tqdm bar on stderr (main process only).
        stop_after_epochs: stop after this many epochs *of this call* without changing the
            schedule (what a kill after an epoch looks like; used by the resume test).

    Raises:
        DataError: the dataset fails its check (the first problems are named).
        ConfigError: a checkpoint from another model config, or a run folder already used.
        TrainingDiverged: NaN/inf loss (epoch, step and images named; last.pt kept).
    """
    if epochs is not None:
        cfg = dataclasses.replace(cfg, epochs=int(epochs))
    info = dd.setup_distributed()
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    run = Path(out or cfg.out)
    if info.main:
        _refuse_stale_run(run, resume)
    dd.barrier(info)
    s = _build_session(cfg, info, run, data, resume)
    if info.main:
        run.mkdir(parents=True, exist_ok=True)
        (run / "config.yaml").write_text(dump_config(cfg), encoding="utf-8")
    t_start = time.monotonic()
    pairs: list = []
    end = (
        cfg.epochs
        if stop_after_epochs is None
        else min(cfg.epochs, s.start_epoch + stop_after_epochs)
    )
    for epoch in range(s.start_epoch, end):
        t0 = time.monotonic()
        losses, images = _train_epoch(s, epoch, show_progress)
        train_s = time.monotonic() - t0
        dd.check_in_sync(s.model, info, epoch)
        if info.main:
            pairs = _end_epoch(s, epoch, losses, images * info.world, train_s, t0)
        dd.barrier(info)
        # every process stops together: each one's own clock could end it an epoch apart
        spent = time.monotonic() - t_start > cfg.time_budget_min * 60
        if cfg.time_budget_min > 0 and dd.any_true(spent, info):
            break
    if info.main and s.history:
        write_plots(run, dict(enumerate(s.data.names)), pairs)
    dd.barrier(info)
    return TrainResult(run, run / "last.pt", run / "best.pt", s.history, s.metrics, s.model)


def _refuse_stale_run(run: Path, resume: bool) -> None:
    if resume:
        if not (run / "last.pt").is_file():
            raise ConfigError("nothing to resume: no last.pt here", run)
    elif (run / "last.pt").exists():
        raise ConfigError(
            "already holds a training run (last.pt); pass --resume to continue it "
            "or choose another --out",
            run,
        )


def _build_session(
    cfg: TrainConfig, info: dd.DistInfo, run: Path, data: str | Path | None, resume: bool
) -> _Session:
    data_path = data or cfg.data
    if data_path is None:
        raise ConfigError("no dataset: pass --data or set 'data' in the training config")
    td = open_training_data(data_path, cfg.max_images, cfg.max_val_images)
    model_cfg = resolve_model_config(cfg.model).for_data(len(td.names), td.channels)
    ckpt = None
    if resume:
        ckpt = load_checkpoint(run / "last.pt")
        check_same_model(checkpoint_model_config(ckpt, run / "last.pt"), model_cfg, run / "last.pt")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)  # the initial weights, without touching the caller's RNG
        # channels-last convolutions: about 12 % faster forward + backward on CPU (measured
        # on the n model at 320 px); the weights and checkpoints are the same
        # a fine-tune's start weights replace the encoder's pretrained ones: not loaded twice
        model = create_model(model_cfg, init_weights=not cfg.weights).to(
            info.device, memory_format=torch.channels_last
        )
    start = None
    if cfg.weights and not resume:
        start = _load_start_weights(model, model_cfg, cfg.weights)
    augmenter = None
    aug_cfg = augment_config(cfg)
    if aug_cfg is not None:
        from skysense.datasets import build_augmenter

        augmenter = build_augmenter(aug_cfg)
    dataset = TrainDataset(
        td.train, cfg.imgsz, model_cfg.in_channels, augmenter, cfg.seed, cache=cfg.cache
    )
    sampler = DistributedSampler(
        dataset, num_replicas=info.world, rank=info.rank, shuffle=True, seed=cfg.seed
    )
    loader = DataLoader(
        dataset,
        batch_size=cfg.batch,
        sampler=sampler,
        num_workers=cfg.workers,
        collate_fn=collate,
        drop_last=len(dataset) >= 2 * cfg.batch * info.world,
        persistent_workers=False,
    )
    steps = max(len(loader), 1)
    optimizer = build_optimizer(model, cfg)
    s = _Session(
        cfg,
        info,
        run,
        td,
        model_cfg,
        model,
        model,
        ModelEMA(model, cfg.ema_decay, cfg.ema_tau),
        optimizer,
        build_scheduler(optimizer, cfg, steps),
        SegmentationLoss(model_cfg.nc, model_cfg.reg_max, cfg.loss),
        dataset,
        sampler,
        loader,
        steps,
        use_amp(cfg.amp, info.device),
    )
    if model_cfg.pretrained:
        from skysense.training.pretrained import provenance

        s.init_weights = provenance(model_cfg.pretrained)
    if start is not None:
        s.init_weights = start
    if ckpt is not None:
        _restore(s, ckpt)
    if info.distributed:
        s.net = (
            DDP(model, device_ids=[info.device.index]) if info.device.type == "cuda" else DDP(model)
        )
    return s


def _load_start_weights(
    model: torch.nn.Module, model_cfg: ModelConfig, path: str
) -> dict[str, Any]:
    """Load a checkpoint's EMA weights into a new model (a fine-tune); its provenance record.

    Raises:
        ConfigError: the checkpoint's network is not the one this recipe builds.
        ModelFormatError: not a readable skysense checkpoint.
    """
    ckpt = load_checkpoint(path)
    check_same_model(checkpoint_model_config(ckpt, path), model_cfg, path)
    weights = ckpt.get("ema") if ckpt.get("ema") is not None else ckpt["model"]
    model.load_state_dict(weights)
    return {"source": "checkpoint", "path": str(path),
            "its_init": dict(ckpt.get("init_weights", {"source": "random"}))}


def _restore(s: _Session, ckpt: dict[str, Any]) -> None:
    s.model.load_state_dict(ckpt["model"])
    s.ema.ema.load_state_dict(ckpt["ema"])
    s.ema.updates = int(ckpt["ema_updates"])
    s.optimizer.load_state_dict(ckpt["optimizer"])
    s.scheduler.load_state_dict(ckpt["scheduler"])
    s.start_epoch = int(ckpt["epoch"])
    s.best_fitness = float(ckpt.get("best_fitness", -1.0))
    s.history = list(ckpt.get("history", []))
    s.init_weights = dict(ckpt.get("init_weights", s.init_weights))
    s.metrics = dict(ckpt.get("metrics", {}))
    torch.set_rng_state(ckpt["rng"]["torch"])


def _train_epoch(s: _Session, epoch: int, show_progress: bool) -> tuple[list[float], int]:
    """One pass over the training split: the mean weighted loss terms and the images seen."""
    cfg, info = s.cfg, s.info
    s.net.train()
    s.sampler.set_epoch(epoch)
    s.dataset.set_epoch(epoch)
    sums = torch.zeros(len(LOSS_NAMES))
    n = seen = 0
    bar = (
        progress_bar(s.steps, f"epoch {epoch + 1}/{cfg.epochs}", "batch")
        if info.main and show_progress
        else None
    )
    for i, batch in enumerate(s.loader):
        images = batch["images"].to(info.device).float().div_(255)
        images = images.contiguous(memory_format=torch.channels_last)
        if cfg.jitter > 0:
            images = photometric_jitter(
                images, cfg.jitter, seeded_generator(cfg.seed, epoch, i, info.rank)
            )
        targets = {k: batch[k].to(info.device) for k in ("boxes", "classes", "valid", "masks")}
        with autocast(s.amp, info.device):
            raw = s.net(images)
        loss, terms = s.criterion(to_float32(raw) if s.amp else raw, targets)
        if dd.any_true(not bool(torch.isfinite(loss)), info):
            raise TrainingDiverged(
                f"loss is {loss.item()} at epoch {epoch + 1}, step {i + 1} of {s.steps} "
                f"(global step {epoch * s.steps + i + 1}; "
                f"training images {batch['index'].tolist()}); "
                "stopped, the last good checkpoint is kept",
                s.run / "last.pt",
            )
        s.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(s.model.parameters(), max_norm=10.0)
        s.optimizer.step()
        s.scheduler.step()
        s.ema.update(s.model)
        sums += terms.cpu()
        n += 1
        seen += len(images)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(
                {k: f"{v:.3f}" for k, v in zip(LOSS_NAMES, (sums / n).tolist(), strict=True)},
                refresh=False,
            )
    if bar is not None:
        bar.close()
    return (sums / max(n, 1)).tolist(), seen


def _end_epoch(
    s: _Session, epoch: int, losses: list[float], images: int, train_s: float, t0: float
) -> list:
    """Validate, then write last.pt / best.pt atomically and results.csv (main process)."""
    cfg = s.cfg
    metrics, ev, pairs = validate(
        s.ema.ema,
        s.data.val,
        cfg.imgsz,
        dict(enumerate(s.data.names)),
        conf=cfg.val_conf,
        iou=cfg.val_iou,
        max_det=cfg.max_det,
        device=s.info.device,
        keep=cfg.plot_samples,
    )
    row = {
        "epoch": epoch + 1,
        **{f"train/{k}_loss": float(v) for k, v in zip(LOSS_NAMES, losses, strict=True)},
        **{f"val/{k}": float(metrics.get(k, 0.0)) for k in METRIC_COLUMNS},
        "lr": s.optimizer.param_groups[0]["lr"],
        "images": images,
        "train_s": train_s,
        "time_s": time.monotonic() - t0,
    }
    s.history.append(row)
    s.metrics = metrics
    fit = fitness(metrics)
    is_best = fit > s.best_fitness
    s.best_fitness = max(fit, s.best_fitness)
    state = {
        "model_config": model_config_dict(s.model_cfg),
        "init_weights": s.init_weights,
        "train_config": to_plain(cfg),
        "names": list(s.data.names),
        "imgsz": cfg.imgsz,
        "channels": s.model_cfg.in_channels,
        "model": s.model.state_dict(),
        "ema": s.ema.ema.state_dict(),
        "ema_updates": s.ema.updates,
        "optimizer": s.optimizer.state_dict(),
        "scheduler": s.scheduler.state_dict(),
        "epoch": epoch + 1,
        "best_fitness": s.best_fitness,
        "rng": {"torch": torch.get_rng_state()},
        "history": s.history,
        "metrics": {k: v for k, v in metrics.items() if isinstance(v, int | float)},
        "curves": {k: torch.as_tensor(v) for k, v in ev.curves("mask").items()},
    }
    save_checkpoint(s.run / "last.pt", state)
    if cfg.save_epochs:
        light = {k: v for k, v in state.items() if k not in ("model", "optimizer", "scheduler")}
        save_checkpoint(s.run / "epochs" / f"epoch{epoch + 1:03d}.pt", light)
    if is_best:
        save_checkpoint(s.run / "best.pt", state)
    write_results_csv(s.run / "results.csv", s.history)
    return pairs


__all__ = ["TrainResult", "TrainingDiverged", "fitness", "seeded_generator", "train", "unwrap"]
