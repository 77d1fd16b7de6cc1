"""skysense.training: the segmenter (smp encoder, PAN neck, YOLOv8-seg head), its loss, the
trainer (single process or torchrun/DDP), checkpoints and torch-side prediction.

Names are imported lazily so ``import skysense.training`` does not pull in torch until used.

    from skysense.training import load_model, TorchSegmenter, train, load_train_config
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "ModelConfig": "skysense.training.config",
    "TrainConfig": "skysense.training.config",
    "LossConfig": "skysense.training.config",
    "load_train_config": "skysense.training.config",
    "resolve_model_config": "skysense.training.config",
    "MODELS": "skysense.training.model",
    "YoloSegModel": "skysense.training.model",
    "create_model": "skysense.training.model",
    "count_parameters": "skysense.training.model",
    "SegmentationLoss": "skysense.training.loss",
    "TaskAlignedAssigner": "skysense.training.assigner",
    "load_checkpoint": "skysense.training.checkpoint",
    "load_model": "skysense.training.checkpoint",
    "save_checkpoint": "skysense.training.checkpoint",
    "TorchSegmenter": "skysense.training.predict",
    "segment_batch": "skysense.training.predict",
    "train": "skysense.training.trainer",
    "TrainResult": "skysense.training.trainer",
    "TrainingDiverged": "skysense.training.trainer",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'skysense.training' has no attribute {name!r}")
