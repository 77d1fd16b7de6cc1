"""From dataset Samples to training batches: augmentation, letterbox, instance targets.

Randomness: the augmentation of sample ``i`` in epoch ``e`` draws from
``np.random.default_rng((seed, e, i))``, so a batch does not depend on the worker that built it,
on the number of workers or processes, or on whether the run was resumed. This is stronger
than seeding each worker from (seed, worker, epoch) (what albumentations' per-worker seeding
gives), which would still tie the draws to the worker layout.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import cv2
import numpy as np
import torch

from skysense.datasets.sample import Sample
from skysense.formats.model import PAD_VALUE, Letterbox, letterbox


def to_channels(image: np.ndarray, channels: int) -> np.ndarray:
    """A BGR/gray uint8 image as the network's channels: (H, W, 3) RGB or (H, W, 1) gray."""
    if channels == 1:
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        return gray[..., None] if gray.ndim == 2 else gray
    if image.ndim == 2 or image.shape[2] == 1:
        return np.repeat(image.reshape(image.shape[0], image.shape[1], 1), 3, axis=2)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def prepare_image(image: np.ndarray, imgsz: int, channels: int) -> tuple[np.ndarray, Letterbox]:
    """Letterbox an image to (imgsz, imgsz) and return it CHW uint8 with its geometry.

    The same steps as Ultralytics' predictor (letterbox with 114, BGR -> RGB, HWC -> CHW);
    dividing by 255 happens on the device.
    """
    fitted, box = letterbox(to_channels(image, channels), (imgsz, imgsz), pad_value=PAD_VALUE)
    return np.ascontiguousarray(fitted.transpose(2, 0, 1)), box


def encode_sample(sample: Sample, imgsz: int, channels: int) -> dict[str, Any]:
    """One sample as network input and targets at input resolution.

    Returns:
        ``image`` (C, S, S) uint8, ``masks`` (N, S, S) uint8 0/1, ``boxes`` (N, 4) float32 xyxy
        (the tight box of each letterboxed mask), ``classes`` (N,) int64. Instances whose mask
        is empty after augmentation and letterboxing are dropped.
    """
    image, box = prepare_image(sample.image, imgsz, channels)
    masks, boxes, classes = [], [], []
    new_h, new_w = box.new_shape
    for m, c in zip(np.asarray(sample.masks), np.asarray(sample.classes), strict=True):
        small = (
            cv2.resize(m.astype(np.uint8) * 255, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
            > 127
        )
        ys, xs = np.nonzero(small)
        if len(xs) == 0:
            continue
        full = np.zeros((imgsz, imgsz), np.uint8)
        full[box.top : box.top + new_h, box.left : box.left + new_w] = small
        masks.append(full)
        boxes.append(
            [
                xs.min() + box.left,
                ys.min() + box.top,
                xs.max() + 1 + box.left,
                ys.max() + 1 + box.top,
            ]
        )
        classes.append(int(c))
    n = len(masks)
    return {
        "image": torch.from_numpy(image),
        "masks": torch.from_numpy(np.stack(masks) if n else np.zeros((0, imgsz, imgsz), np.uint8)),
        "boxes": torch.tensor(boxes, dtype=torch.float32).reshape(n, 4),
        "classes": torch.tensor(classes, dtype=torch.int64),
        "index": int(sample.extra.get("index", -1)) if sample.extra else -1,
    }


class TrainDataset(torch.utils.data.Dataset):
    """Samples -> (augmented) training items; ``set_epoch`` changes the augmentation draws.

    Args:
        samples: a lazy sequence of Samples (``skysense.datasets.open_dataset``).
        imgsz: network input side.
        channels: network input channels.
        augmenter: ``callable(sample, rng) -> sample`` (``build_augmenter``), or None.
        seed: the run's seed.
    """

    def __init__(
        self,
        samples: Sequence[Sample],
        imgsz: int,
        channels: int,
        augmenter: Callable[[Sample, np.random.Generator], Sample] | None = None,
        seed: int = 0,
    ) -> None:
        self.samples, self.imgsz, self.channels = samples, imgsz, channels
        self.augmenter, self.seed, self.epoch = augmenter, seed, 0

    def set_epoch(self, epoch: int) -> None:
        """Use the augmentation draws of this epoch."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> dict[str, Any]:
        sample = self.samples[i]
        if self.augmenter is not None:
            sample = self.augmenter(sample, np.random.default_rng((self.seed, self.epoch, int(i))))
        item = encode_sample(sample, self.imgsz, self.channels)
        item["index"] = int(i)
        return item


def collate(items: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    """Stack images; pad instances to the batch's largest count (``valid`` marks real ones)."""
    b = len(items)
    m = max((len(it["classes"]) for it in items), default=0)
    size = items[0]["image"].shape[1:]
    masks = torch.zeros((b, m, *size), dtype=torch.uint8)
    boxes = torch.zeros((b, m, 4), dtype=torch.float32)
    classes = torch.zeros((b, m), dtype=torch.int64)
    valid = torch.zeros((b, m), dtype=torch.bool)
    for j, it in enumerate(items):
        n = len(it["classes"])
        masks[j, :n], boxes[j, :n], classes[j, :n], valid[j, :n] = (
            it["masks"],
            it["boxes"],
            it["classes"],
            True,
        )
    return {
        "images": torch.stack([it["image"] for it in items]),
        "masks": masks,
        "boxes": boxes,
        "classes": classes,
        "valid": valid,
        "index": torch.tensor([it["index"] for it in items]),
    }


class Head(Sequence):
    """The first ``n`` items of a sequence, lazily (``max_images`` in the recipe)."""

    def __init__(self, seq: Sequence, n: int) -> None:
        self.seq, self.n = seq, min(n, len(seq)) if n > 0 else len(seq)

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> Any:  # type: ignore[override]
        if isinstance(i, slice):
            return [self.seq[j] for j in range(*i.indices(self.n))]
        if not -self.n <= i < self.n:
            raise IndexError(i)
        return self.seq[i % self.n]


__all__ = ["Head", "TrainDataset", "collate", "encode_sample", "prepare_image", "to_channels"]
