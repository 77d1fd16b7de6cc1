"""Optional dependencies: import them where used and say which extra installs them."""

from __future__ import annotations

import importlib
from types import ModuleType

_EXTRA_OF = {
    "torch": "train",
    "torchvision": "train",
    "segmentation_models_pytorch": "train",
    "kornia": "train",
    "albumentations": "train",
    "onnx": "train",
    "onnxslim": "train",
    "ultralytics": "dev",
    "octomap": "",
}


def require(module: str, purpose: str = "") -> ModuleType:
    """Import an optional module or raise ImportError with the pip command that installs it.

    Args:
        module: the import name (``"torch"``).
        purpose: what it is needed for, for the message.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        extra = _EXTRA_OF.get(module.split(".")[0], "train")
        target = f"skysense[{extra}]" if extra else "skysense"
        why = f" for {purpose}" if purpose else ""
        raise ImportError(f"{module} is needed{why}: pip install '{target}'") from exc
