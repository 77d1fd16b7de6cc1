"""Checkpoints: atomic writes, strict reading, and the model rebuilt from its stored config.

A checkpoint is a dict of plain types and tensors (``torch.load(weights_only=True)`` reads it,
so loading one never runs code). It is written beside its target and moved into place after
an fsync (``skysense.core.files.open_atomic``): a kill at any moment leaves either the old or
the new file, never half.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from skysense.core.config import parse_config, to_plain
from skysense.core.errors import ConfigError, ModelFormatError
from skysense.core.files import open_atomic
from skysense.formats.checkpoint import FORMAT, refusal
from skysense.training.config import ModelConfig
from skysense.training.model import create_model


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` (plus the format tag) to ``path`` atomically."""
    path = Path(path)
    with open_atomic(path, "wb") as f:
        torch.save({"format": FORMAT, **state}, f)
        f.flush()
        os.fsync(f.fileno())  # on disk before it replaces the old file
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a skysense checkpoint onto the CPU.

    Raises:
        ModelFormatError: missing, unreadable, or not a skysense checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFormatError("checkpoint not found", path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt/foreign file
        raise ModelFormatError(refusal(path, exc), path) from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ModelFormatError(f"not a skysense checkpoint (expected format {FORMAT!r})", path)
    return ckpt


def checkpoint_model_config(ckpt: dict[str, Any], path: str | Path = "<checkpoint>") -> ModelConfig:
    """The ModelConfig a checkpoint was trained with."""
    try:
        return parse_config(ckpt["model_config"], ModelConfig, source=str(path))
    except (KeyError, ConfigError) as exc:
        raise ModelFormatError(f"checkpoint has no usable model config ({exc})", path) from exc


def check_same_model(stored: ModelConfig, wanted: ModelConfig, path: str | Path) -> None:
    """Refuse a checkpoint whose network differs from the one the config builds.

    Raises:
        ConfigError: naming each differing field with both values.
    """
    if stored == wanted:
        return
    diffs = [
        f"{f.name}: checkpoint {getattr(stored, f.name)!r} vs config {getattr(wanted, f.name)!r}"
        for f in dataclasses.fields(ModelConfig)
        if getattr(stored, f.name) != getattr(wanted, f.name)
    ]
    raise ConfigError(
        "checkpoint was trained with another model config ("
        + "; ".join(diffs)
        + "); use the config it was trained with or start a new run with another --out",
        path,
    )


def load_model(path: str | Path, use_ema: bool = True) -> nn.Module:
    """The network of a checkpoint, in eval mode on the CPU (EMA weights unless ``use_ema=False``).

    Example (what the ONNX exporter does)::

        model = load_model("runs/train/best.pt")
        model.export = True
        output0, output1 = model(torch.zeros(1, model.cfg.in_channels, 320, 320))
    """
    ckpt = load_checkpoint(path)
    model = create_model(checkpoint_model_config(ckpt, path), init_weights=False)
    weights = ckpt.get("ema") if use_ema and ckpt.get("ema") is not None else ckpt.get("model")
    try:
        model.load_state_dict(weights)
    except (RuntimeError, TypeError) as exc:
        raise ModelFormatError(f"weights do not fit the stored model config ({exc})", path) from exc
    return model.eval()


def model_config_dict(cfg: ModelConfig) -> dict[str, Any]:
    """A ModelConfig as the plain dict a checkpoint stores."""
    return to_plain(cfg)
