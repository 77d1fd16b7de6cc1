"""From dataset Samples to training batches: fit, augmentation, letterbox, instance targets.

Each sample is first resized to the size the letterbox would give it (``fit_to_input``), then
augmented, then padded: the per-sample work (albumentations, mask tracing) runs on the network's
pixels, not the file's, as Ultralytics' loader does (``load_image`` resizes first). For a 640x480
file at 320 px that is a quarter of the pixels; the un-augmented result is the same as
letterboxing the file directly. ``cache=True`` keeps the fitted samples in memory (masks
bit-packed), so from the second epoch on no file is read or decoded.

Randomness: the augmentation of sample ``i`` in epoch ``e`` draws from
``np.random.default_rng((seed, e, i))``, so a batch does not depend on the worker that built it,
on the number of workers or processes, or on whether the run was resumed. This is stronger
than seeding each worker from (seed, worker, epoch) (what albumentations' per-worker seeding
gives), which would still tie the draws to the worker layout.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch

from skysense.datasets.sample import Sample
from skysense.formats.model import PAD_VALUE, Letterbox, input_hw, letterbox, letterbox_params


def to_channels(image: np.ndarray, channels: int) -> np.ndarray:
    """A BGR/gray uint8 image as the network's channels: (H, W, 3) RGB or (H, W, 1) gray."""
    if channels == 1:
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        return gray[..., None] if gray.ndim == 2 else gray
    if image.ndim == 2 or image.shape[2] == 1:
        return np.repeat(image.reshape(image.shape[0], image.shape[1], 1), 3, axis=2)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


#: a network input size: one side (square) or (height, width)
ImgSize = int | tuple[int, int]


def prepare_image(image: np.ndarray, imgsz: ImgSize, channels: int) -> tuple[np.ndarray, Letterbox]:
    """Letterbox an image to the input size and return it CHW uint8 with its geometry.

    The same steps as Ultralytics' predictor (letterbox with 114, BGR -> RGB, HWC -> CHW);
    dividing by 255 happens on the device.
    """
    fitted, box = letterbox(to_channels(image, channels), input_hw(imgsz), pad_value=PAD_VALUE)
    return np.ascontiguousarray(fitted.transpose(2, 0, 1)), box


def fit_to_input(sample: Sample, imgsz: ImgSize, scaleup: bool = True) -> tuple[Sample, float]:
    """The sample resized (bilinear, the letterbox's rounding) to fit the network input.

    Returns the resized sample (polygons dropped: training and validation use the masks) and
    the linear scale, so pixel-area thresholds can be kept in the file's pixels. Masks are
    resized bilinearly and thresholded at 0.5; masks that vanish are dropped. A sample that
    already has the fitted size is returned as it is.
    """
    box = letterbox_params(sample.image.shape[:2], input_hw(imgsz), scaleup=scaleup)
    new_h, new_w = box.new_shape
    if (new_h, new_w) == sample.image.shape[:2]:
        return sample, 1.0
    image = cv2.resize(sample.image, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    masks = np.zeros((len(sample.masks), new_h, new_w), bool)
    for i, m in enumerate(np.asarray(sample.masks)):
        masks[i] = _resize_mask(m, new_w, new_h)
    keep = masks.reshape(len(masks), -1).any(1) if len(masks) else np.zeros(0, bool)
    fitted = dataclasses.replace(
        sample,
        image=image,
        masks=masks[keep],
        classes=np.asarray(sample.classes)[keep],
        polygons=[],
    )
    return fitted, float(box.gain)


def _resize_mask(mask: np.ndarray, w: int, h: int) -> np.ndarray:
    return cv2.resize(mask.astype(np.uint8) * 255, (w, h), interpolation=cv2.INTER_LINEAR) > 127


def encode_sample(sample: Sample, imgsz: ImgSize, channels: int) -> dict[str, Any]:
    """One sample as network input and targets at input resolution.

    Returns:
        ``image`` (C, H, W) uint8, ``masks`` (N, H, W) uint8 0/1, ``boxes`` (N, 4) float32 xyxy
        (the tight box of each letterboxed mask), ``classes`` (N,) int64. Instances whose mask
        is empty after augmentation and letterboxing are dropped.
    """
    image, box = prepare_image(sample.image, imgsz, channels)
    in_h, in_w = box.input_shape
    masks, boxes, classes = [], [], []
    new_h, new_w = box.new_shape
    for m, c in zip(np.asarray(sample.masks), np.asarray(sample.classes), strict=True):
        small = m if m.shape == (new_h, new_w) else _resize_mask(m, new_w, new_h)
        small_u8 = small.astype(np.uint8)
        x, y, w, h = cv2.boundingRect(small_u8)  # the tight box of the non-zero pixels
        if w == 0:
            continue
        full = np.zeros((in_h, in_w), np.uint8)
        full[box.top : box.top + new_h, box.left : box.left + new_w] = small_u8
        masks.append(full)
        boxes.append([x + box.left, y + box.top, x + w + box.left, y + h + box.top])
        classes.append(int(c))
    n = len(masks)
    return {
        "image": torch.from_numpy(image),
        "masks": torch.from_numpy(np.stack(masks) if n else np.zeros((0, in_h, in_w), np.uint8)),
        "boxes": torch.tensor(boxes, dtype=torch.float32).reshape(n, 4),
        "classes": torch.tensor(classes, dtype=torch.int64),
        "index": int(sample.extra.get("index", -1)) if sample.extra else -1,
    }


class TrainDataset(torch.utils.data.Dataset):
    """Samples -> (augmented) training items; ``set_epoch`` changes the augmentation draws.

    Args:
        samples: a lazy sequence of Samples (``skysense.datasets.open_dataset``).
        imgsz: network input (one side, or (height, width)).
        channels: network input channels.
        augmenter: an ``Augmenter`` (``build_augmenter``), any ``callable(sample, rng)``, or
            None.
        seed: the run's seed.
        cache: keep the fitted (resized, un-augmented) samples in memory after first use.
    """

    def __init__(
        self,
        samples: Sequence[Sample],
        imgsz: ImgSize,
        channels: int,
        augmenter: Callable[..., Sample] | None = None,
        seed: int = 0,
        cache: bool = False,
    ) -> None:
        self.samples, self.imgsz, self.channels = samples, imgsz, channels
        self.augmenter, self.seed, self.epoch = augmenter, seed, 0
        self.cache: dict[int, _Packed] | None = {} if cache else None

    def set_epoch(self, epoch: int) -> None:
        """Use the augmentation draws of this epoch."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.samples)

    def _fitted(self, i: int) -> tuple[Sample, float]:
        if self.cache is not None and i in self.cache:
            return self.cache[i].unpack()
        fitted, scale = fit_to_input(self.samples[i], self.imgsz)
        if self.cache is not None:
            self.cache[i] = _Packed.pack(fitted, scale)
        return fitted, scale

    def __getitem__(self, i: int) -> dict[str, Any]:
        sample, scale = self._fitted(int(i))
        if self.augmenter is not None:
            rng = np.random.default_rng((self.seed, self.epoch, int(i)))
            recipe = getattr(self.augmenter, "cfg", None)
            if recipe is None:
                sample = self.augmenter(sample, rng)
            else:  # the recipe's min_area is in the file's pixels; the sample is now scaled
                sample = self.augmenter(sample, rng, min_area=recipe.min_area * scale**2)
        item = encode_sample(sample, self.imgsz, self.channels)
        item["index"] = int(i)
        return item


@dataclass(frozen=True)
class _Packed:
    """A fitted sample held in memory: the image and the bit-packed instance masks."""

    image: np.ndarray
    bits: np.ndarray
    classes: np.ndarray
    scale: float
    extra: dict

    @classmethod
    def pack(cls, s: Sample, scale: float) -> _Packed:
        bits = np.packbits(np.asarray(s.masks, bool), axis=-1)
        return cls(s.image, bits, s.classes, scale, s.extra)

    def unpack(self) -> tuple[Sample, float]:
        masks = np.unpackbits(self.bits, axis=-1, count=self.image.shape[1]).astype(bool)
        return Sample(self.image, masks, [], self.classes, extra=dict(self.extra)), self.scale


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


__all__ = [
    "Head",
    "ImgSize",
    "TrainDataset",
    "collate",
    "encode_sample",
    "fit_to_input",
    "prepare_image",
    "to_channels",
]
