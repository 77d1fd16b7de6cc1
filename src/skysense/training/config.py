"""Training and model configuration: one frozen dataclass each, loaded with core.config.

``ModelConfig`` is what a checkpoint stores to rebuild its network; ``TrainConfig`` is the
recipe (``configs/train/*.yaml``). ``nc`` and ``in_channels`` of a model come from the
dataset at training time (``ModelConfig.for_data``), so one model yaml serves RGB and
grayscale datasets alike.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from skysense.core.checks import Ge, Gt, Interval, OneOf, checked
from skysense.core.config import load_config, parse_config
from skysense.core.errors import ConfigError
from skysense.core.paths import config_path, known_configs
from skysense.formats.model import input_hw

_Width = Annotated[int, Interval(ge=8, le=4096)]
#: the largest network input side, px
MAX_IMGSZ = 8192


@dataclass(frozen=True)
@checked()
class ModelConfig:
    """The network: an smp encoder, a light PAN neck and a YOLOv8-seg head.

    Attributes:
        arch: key of ``skysense.training.model.MODELS``.
        encoder: a segmentation-models-pytorch encoder name (weights are never downloaded).
        neck_channels: widths of the neck's P3, P4, P5 outputs (strides 8, 16, 32).
        proto_channels: hidden width of the prototype branch (Ultralytics' ``npr``).
        reg_max: DFL bins per box side (16 as YOLOv8).
        num_masks: mask coefficients / prototypes per anchor (32 as YOLOv8).
        nc: number of classes (filled from the dataset).
        in_channels: 1 (grayscale) or 3 (RGB), filled from the dataset.
        pretrained: initial encoder weights, a name of ``skysense.training.pretrained.SOURCES``
            (e.g. ``efficientnet-lite0``, from its PyPI package), or empty for random
            initialisation. The network then normalises its [0, 1] input as those weights
            expect, inside the graph, so the ONNX contract stays the same.
    """

    arch: str = "yoloseg"
    encoder: str = "tu-mobilenetv4_conv_small"
    neck_channels: tuple[_Width, _Width, _Width] = (64, 96, 128)
    proto_channels: _Width = 64
    reg_max: Annotated[int, Interval(ge=2, le=64)] = 16
    num_masks: Annotated[int, Interval(ge=1, le=256)] = 32
    nc: Annotated[int, Interval(ge=1, le=1000)] = 1
    in_channels: Annotated[int, OneOf(1, 3)] = 3
    pretrained: str = ""

    def for_data(self, nc: int, in_channels: int) -> ModelConfig:
        """The same network sized for a dataset's classes and channels."""
        return dataclasses.replace(self, nc=int(nc), in_channels=int(in_channels))


@dataclass(frozen=True)
@checked("loss")
class LossConfig:
    """YOLOv8-seg's loss gains and assigner settings (``cfg/default.yaml``, ``utils/tal.py``)."""

    box: Annotated[float, Ge(0)] = 7.5
    cls: Annotated[float, Ge(0)] = 0.5
    dfl: Annotated[float, Ge(0)] = 1.5
    seg: Annotated[float, Ge(0)] = 7.5
    topk: Annotated[int, Interval(ge=1, le=1000)] = 10
    alpha: Annotated[float, Ge(0)] = 0.5
    beta: Annotated[float, Ge(0)] = 6.0


@dataclass(frozen=True)
@checked()
class TrainConfig:
    """A training recipe.

    Attributes:
        model: a model name (``"n"`` -> ``configs/model/n.yaml``) or a model yaml path.
        data: dataset folder or dataset yaml (``--data`` overrides it).
        out: the run folder (``--out`` overrides it).
        epochs: passes over the training split.
        batch: images per step (per process under torchrun).
        imgsz: network input: one side (a square) or [height, width], multiples of 32;
            [288, 384] fits 4:3 images without padding.
        optimizer: ``adamw`` or ``sgd``.
        lr0: peak learning rate; lrf: final lr as a fraction of lr0.
        momentum: SGD momentum / AdamW beta1.
        weight_decay: applied to conv weights only (not BN, not biases).
        warmup_epochs: linear lr warm-up (may be fractional); at least ``warmup_min_steps``.
        schedule: ``cosine`` or ``linear`` decay after warm-up.
        ema_decay: EMA decay (with YOLOv8's ramp ``decay * (1 - exp(-updates / ema_tau))``).
        seed: everything random derives from it (shuffling, augmentation, jitter).
        workers: DataLoader worker processes (0 = in the main process).
        cache: keep every training sample, resized to the input, in memory after its first
            use (about 0.3 MB per 640x480 image at 320 px). Each process keeps its own; with
            DataLoader workers each worker does, and only for one epoch, so it pays with
            ``workers: 0`` (the CPU recipes).
        threads: torch intra-op threads of the process (0 = torch's default, one per core);
            1 is much faster when other jobs share the cores.
        augment: an ``AugmentConfig`` mapping for skysense.datasets (null = no augmentation).
        amp: mixed precision: ``auto`` = bfloat16 autocast where the device computes it
            natively (``skysense.training.precision``), ``bf16`` = always, ``off`` = float32.
        jitter: strength of the batched photometric jitter on the training device (0 = off).
        val_conf, val_iou, max_det: decoding thresholds used for validation.
        max_images: use only the first N training images (0 = all).
        max_val_images: use only the first N validation images (0 = all).
        time_budget_min: stop after the epoch in which this many minutes passed (0 = off).
        plot_samples: validation images drawn with their predicted contours each run.
        save_epochs: also keep each epoch's weights (EMA, no optimizer) as
            ``epochs/epochNNN.pt``, so accuracy can be scored against training time later.
        loss: gains of the loss terms.
        weights: start from this skysense checkpoint's weights (its EMA weights, not its
            optimizer, schedule or epoch): a fine-tune, e.g. of a sim-trained model on real
            labelled photographs. Its model config must be the one this recipe builds.
    """

    model: str = "n"
    data: str | None = None
    out: str = "runs/train"
    epochs: Annotated[int, Interval(ge=1, le=100_000)] = 30
    batch: Annotated[int, Interval(ge=1, le=100_000)] = 8
    imgsz: int | tuple[int, int] = 320
    optimizer: Literal["adamw", "sgd"] = "adamw"
    lr0: Annotated[float, Interval(gt=0, le=10)] = 0.002
    lrf: Annotated[float, Interval(gt=0, le=1)] = 0.05
    momentum: Annotated[float, Interval(ge=0, lt=1)] = 0.9
    weight_decay: Annotated[float, Ge(0)] = 5e-4
    warmup_epochs: Annotated[float, Ge(0)] = 1.0
    warmup_min_steps: Annotated[int, Ge(0)] = 20
    schedule: Literal["cosine", "linear"] = "cosine"
    ema_decay: Annotated[float, Interval(ge=0, lt=1)] = 0.9999
    ema_tau: Annotated[float, Gt(0)] = 200.0
    seed: Annotated[int, Ge(0)] = 0
    workers: Annotated[int, Interval(ge=0, le=256)] = 0
    cache: bool = False
    threads: Annotated[int, Interval(ge=0, le=1024)] = 0
    augment: dict[str, Any] | None = None
    amp: Literal["auto", "bf16", "off"] = "off"
    jitter: Annotated[float, Interval(ge=0, le=1)] = 0.0
    val_conf: Annotated[float, Interval(ge=0, le=1)] = 0.001
    val_iou: Annotated[float, Interval(ge=0, le=1)] = 0.7
    max_det: Annotated[int, Interval(ge=1, le=100_000)] = 300
    max_images: Annotated[int, Ge(0)] = 0
    max_val_images: Annotated[int, Ge(0)] = 0
    time_budget_min: Annotated[float, Ge(0)] = 0.0
    plot_samples: Annotated[int, Interval(ge=0, le=1000)] = 4
    save_epochs: bool = False
    loss: LossConfig = field(default_factory=LossConfig)
    weights: str = ""

    @property
    def input_shape(self) -> tuple[int, int]:
        """The network input as (height, width)."""
        return input_hw(self.imgsz)

    def __post_init__(self) -> None:
        try:
            hw = input_hw(self.imgsz)  # positive multiples of 32 (the largest stride)
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc
        if max(hw) > MAX_IMGSZ:  # a batch of such inputs would not fit any memory
            raise ConfigError(f"imgsz must be at most {MAX_IMGSZ} a side, got {self.imgsz!r}")


def load_train_config(path: str | Path, overrides: dict[str, Any] | None = None) -> TrainConfig:
    """Load ``configs/train/X.yaml`` (unknown keys are refused, naming the key and file)."""
    shipped = ", ".join(known_configs("train"))
    hint = f"or use a shipped recipe: --config {shipped.split(', ')[0]}; shipped: {shipped}"
    cfg = load_config(path, TrainConfig, overrides=overrides, empty_hint=hint)
    if cfg.augment is not None:
        augment_config(cfg, source=str(path))  # validate now, not in the middle of training
    return cfg


def augment_config(cfg: TrainConfig, source: str = "<train config>") -> Any:
    """The recipe's ``augment`` mapping as skysense.datasets' AugmentConfig (None if off)."""
    if cfg.augment is None:
        return None
    from skysense.datasets import AugmentConfig

    return parse_config(dict(cfg.augment), AugmentConfig, source=f"{source} (augment)")


def resolve_model_config(name_or_path: str, base: Path | None = None) -> ModelConfig:
    """A model name (``n``, ``s``) or yaml path as a ModelConfig.

    Args:
        name_or_path: ``"n"`` looks up ``configs/model/n.yaml``; anything with a ``/`` or a
            ``.yaml`` suffix is a path (relative paths are tried against ``base`` and the cwd).
        base: the folder of the file that named it.
    """
    text = str(name_or_path)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        try:
            path = config_path(f"model/{text}.yaml")
        except ConfigError:
            known = ", ".join(known_configs("model"))
            raise ConfigError(f"unknown model '{text}' (known: {known})") from None
        return load_config(path, ModelConfig)
    path = Path(text)
    if not path.is_absolute() and base is not None and (base / path).is_file():
        path = base / path
    return load_config(path, ModelConfig)
