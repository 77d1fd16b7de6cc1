"""What a segmenter returns, whatever it is (ONNX model, torch checkpoint, classical baseline).

Part of the model contract: training, export, inference and the metrics all speak it, so it
lives in ``formats``, the layer below all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Segmentation:
    """Instances found in one image, in that image's pixels.

    Attributes:
        boxes: (N, 4) float, xyxy in image pixels.
        scores: (N,) float confidence.
        classes: (N,) int class ids.
        masks: (N, H, W) bool instance masks.
        timing_ms: per-stage times (``preprocess``, ``inference``, ``postprocess``), where measured.
    """

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    masks: np.ndarray
    timing_ms: dict[str, float] = field(default_factory=dict)

    @property
    def cloud_mask(self) -> np.ndarray:
        """(H, W) bool: the union of the instance masks."""
        return (
            np.any(self.masks, axis=0) if len(self.masks) else np.zeros(self.masks.shape[1:], bool)
        )

    def __len__(self) -> int:
        return len(self.scores)

    @classmethod
    def empty(cls, height: int, width: int) -> Segmentation:
        """No instances in an image of the given size."""
        return cls(
            np.zeros((0, 4)), np.zeros(0), np.zeros(0, int), np.zeros((0, height, width), bool)
        )
