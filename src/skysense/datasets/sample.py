"""The sample type every loader yields and every consumer (training, eval, augment) takes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Sample:
    """One labelled image.

    Attributes:
        image: (H, W) or (H, W, 3) uint8; colour images are BGR, as OpenCV reads them.
        masks: (N, H, W) bool, one mask per instance.
        polygons: N polygons, each (K, 2) float in pixel coordinates (x, y).
        classes: (N,) int class ids.
        path: the image file it came from (None for generated samples).
        mask_path: the mask file, where there is one.
        label_path: the label file, where there is one.
        extra: loader facts (``stem``, ``split``, and ``meta``, the image's metadata.csv row).
        ignore: (H, W) bool, pixels that count in no metric (the dataset's ``ignore_value``),
            or None. No instance covers them. Augmentation does not carry it.
    """

    image: np.ndarray
    masks: np.ndarray
    polygons: list[np.ndarray]
    classes: np.ndarray
    path: Path | None = None
    mask_path: Path | None = None
    label_path: Path | None = None
    extra: dict = field(default_factory=dict)
    ignore: np.ndarray | None = None

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return int(self.image.shape[0])

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return int(self.image.shape[1])

    @property
    def channels(self) -> int:
        """1 for grayscale, 3 for colour."""
        return 1 if self.image.ndim == 2 else int(self.image.shape[2])

    @property
    def cloud_mask(self) -> np.ndarray:
        """(H, W) bool: the union of the instance masks."""
        if len(self.masks) == 0:
            return np.zeros(self.image.shape[:2], bool)
        return np.any(self.masks, axis=0)
