"""The predictor behind a ``--model`` argument: a skysense checkpoint, an ONNX file, classical.

It lives above both ``training`` (``.pt``, torch) and ``inference`` (``.onnx``, torch-free) and
imports each only for the kind asked for, so ``eval --model x.onnx`` never imports torch and
neither of those layers imports the other.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from skysense.core.errors import ConfigError, DataError, ModelFormatError


def build_predictor(model: str, conf: float, iou: float, imgsz: int | None, max_det: int) -> Any:
    """The segmenter behind ``--model``: ``classical``, a ``.onnx`` file or a ``.pt`` checkpoint.

    The model modules are imported here, lazily, so ``eval --model classical`` and ONNX
    evaluation never import torch.

    Raises:
        DataError: the model file does not exist.
        ModelFormatError: an unknown model kind, or that kind's runtime is not installed.
    """
    if model == "classical":
        from skysense.inference.classical import ClassicalSegmenter

        return ClassicalSegmenter()
    path = Path(model)
    suffix = path.suffix.lower()
    if suffix not in (".onnx", ".pt"):
        raise ModelFormatError("expected a .onnx file, a .pt checkpoint or 'classical'", path)
    if not path.is_file():
        raise DataError("model file not found", path)
    if suffix == ".onnx":
        try:
            from skysense.inference import Segmenter
        except ImportError as exc:
            raise ModelFormatError(f"ONNX models are not available here ({exc})", path) from exc
        kwargs: dict[str, Any] = {"conf": conf, "iou": iou, "max_det": max_det}
        if imgsz:
            kwargs["imgsz"] = imgsz
        return Segmenter(path, **kwargs)
    try:
        from skysense.training.predict import TorchSegmenter
    except ImportError as exc:
        hint = ".pt checkpoints need the training extra (pip install skysense[train])"
        raise ModelFormatError(f"{hint}: {exc}", path) from exc
    kwargs = {"conf": conf, "iou": iou, "max_det": max_det}
    if imgsz:
        kwargs["imgsz"] = imgsz
    try:
        return TorchSegmenter(path, **kwargs)
    except ValueError as exc:  # e.g. an imgsz the network cannot take
        raise ConfigError(str(exc), path) from exc
