"""The mask source of a run by name: an ONNX file, the shipped model, or the classical one.

``skysense run --model`` and every run of a campaign open their segmenter here, so both
resolve ``--model`` the same way.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def open_segmenter(model: str | Path | None, conf: float | None = None,
                   threads: int | None = None) -> Any:
    """A segmenter for ``model``: a .onnx path, ``"classical"``, or None / ``"shipped"``.

    Args:
        model: what ``--model`` names; None or ``"shipped"`` is the model in the package.
        conf: the confidence threshold (None: the model's own).
        threads: onnxruntime intra-op threads (None: all cores).

    Raises:
        ModelFormatError: the file is not a model skysense can run, or the shipped one is
            missing.
    """
    if model == "classical":
        from skysense.inference.classical import ClassicalSegmenter

        return ClassicalSegmenter()
    from skysense.core.paths import shipped_model
    from skysense.inference.segmenter import Segmenter

    path = shipped_model() if model in (None, "shipped") else model
    return Segmenter(path, conf=conf, threads=threads)
