"""Augmentation with albumentations: one pipeline for image, instance masks and polygons.

This is the only module that imports albumentations (DESIGN.md: it may be swapped out, and
it contacts PyPI at import unless ``NO_ALBUMENTATIONS_UPDATE=1`` is set first, which this
module does). albumentations imports torch, so ``skysense.datasets`` imports this module
only when ``build_augmenter`` / ``Augmenter`` is first used.

How the targets stay together: the image and every instance mask go through one
``A.Compose`` call (masks with nearest-neighbour interpolation), so they share every random
parameter. Polygons are not transformed as keypoints (a crop or rotation would leave them
unclipped and self-intersecting); they are re-traced from the transformed instance masks.
An instance cut in two by a crop becomes two instances of its class; pieces smaller than
``min_area`` are dropped.

Randomness comes only from the ``np.random.Generator`` passed to each call: every
transform gets its own seed drawn from it (albumentations' ``Compose.set_random_seed``
would give all transforms the same seed, so all their ``p`` draws would agree).
Grayscale images are replicated to three channels for the pipeline (fog and sun flare
need colour) and converted back; images are BGR outside and RGB inside, as
albumentations' colour transforms expect.
"""

from __future__ import annotations

import os

os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")

import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

import albumentations as A
import cv2
import numpy as np

from skysense.core.errors import ConfigError
from skysense.datasets.augment_config import AugmentConfig
from skysense.datasets.convert import split_entries
from skysense.datasets.layout import Entry, resolve_layout
from skysense.datasets.loader import load_sample
from skysense.datasets.polygons import mask_to_instances
from skysense.datasets.sample import Sample
from skysense.datasets.writers import (
    binary_mask_image,
    label_lines,
    staged_output,
    write_dataset_yaml,
    write_image,
    write_label_file,
    write_sample,
)


def _build_transform(spec) -> A.BasicTransform:
    cls = getattr(A, spec.name)
    try:
        return cls(**spec.params, p=spec.p, strict=True)
    except (ValueError, TypeError) as exc:
        first = str(exc).strip().splitlines()
        raise ConfigError(f"transform {spec.name}: {' '.join(first[:3])}") from exc


class Augmenter:
    """A built recipe: ``augmenter(sample, rng) -> Sample``.

    The same object serves training (online, per sample) and ``skysense data augment``
    (offline); it holds no per-call state, so one instance can be copied into workers.
    """

    def __init__(self, cfg: AugmentConfig) -> None:
        self.cfg = cfg
        self.compose = A.Compose([_build_transform(s) for s in cfg.transforms], strict=True)

    def _reseed(self, rng: np.random.Generator) -> None:
        def walk(t: object) -> None:
            t.set_random_seed(int(rng.integers(0, 2**31 - 1)))
            for child in getattr(t, "transforms", []):
                walk(child)

        walk(self.compose)

    def __call__(
        self, sample: Sample, rng: np.random.Generator, min_area: float | None = None
    ) -> Sample:
        """Augment one sample (the input is not modified).

        Args:
            sample: the sample (image (H, W) or (H, W, 3) uint8 BGR; masks (N, H, W)).
            rng: the only source of randomness; the same generator state gives the same output.
            min_area: drop pieces smaller than this (px²); default the recipe's ``min_area``
                (the trainer scales it when it augments a resized sample).

        Returns:
            A new Sample whose masks, polygons and classes follow the transformed image.
        """
        self._reseed(rng)
        gray = sample.image.ndim == 2
        rgb = cv2.cvtColor(sample.image, cv2.COLOR_GRAY2RGB if gray else cv2.COLOR_BGR2RGB)
        masks = [np.ascontiguousarray(m, dtype=np.uint8) for m in sample.masks]
        out = self.compose(image=rgb, masks=masks)
        image = cv2.cvtColor(out["image"], cv2.COLOR_RGB2GRAY if gray else cv2.COLOR_RGB2BGR)
        h, w = image.shape[:2]
        new_masks, polygons, classes = [], [], []
        area = self.cfg.min_area if min_area is None else float(min_area)
        for m, cls in zip(out["masks"], sample.classes, strict=True):
            pieces, polys = mask_to_instances(np.asarray(m), area, self.cfg.epsilon_px)
            new_masks.extend(pieces)
            polygons.extend(polys)
            classes.extend([int(cls)] * len(polys))
        stack = np.stack(new_masks) if new_masks else np.zeros((0, h, w), bool)
        return Sample(
            image=np.ascontiguousarray(image),
            masks=stack,
            polygons=polygons,
            classes=np.array(classes, dtype=np.int64),
            path=sample.path,
            extra={**sample.extra, "augmented": True},
        )


def build_augmenter(cfg: AugmentConfig) -> Augmenter:
    """Build a recipe into an Augmenter (raises ConfigError naming a bad transform argument)."""
    return Augmenter(cfg)


def _copy_original(entry: Entry, split_dir: Path, num_classes: int) -> None:
    """Copy an image with its label and mask, deriving whichever of the two is missing."""
    (split_dir / "images").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(entry.image, split_dir / "images" / entry.image.name)
    sample = (
        None
        if entry.label is not None and entry.mask is not None
        else load_sample(entry, num_classes)
    )
    if entry.label is not None:
        (split_dir / "labels").mkdir(parents=True, exist_ok=True)
        shutil.copyfile(entry.label, split_dir / "labels" / f"{entry.stem}.txt")
    else:
        write_label_file(
            split_dir / "labels" / f"{entry.stem}.txt",
            label_lines(sample.classes, sample.polygons, sample.width, sample.height),
        )
    if entry.mask is not None and entry.mask.suffix.lower() == ".png":
        (split_dir / "masks").mkdir(parents=True, exist_ok=True)
        shutil.copyfile(entry.mask, split_dir / "masks" / f"{entry.stem}.png")
    else:
        sample = sample or load_sample(entry, num_classes)
        write_image(split_dir / "masks" / f"{entry.stem}.png", binary_mask_image(sample.cloud_mask))


def augment_dataset(
    src: str | Path,
    out: str | Path,
    cfg: AugmentConfig,
    copies: int = 1,
    seed: int = 0,
    splits: Sequence[str] = ("train",),
    keep_originals: bool = True,
    progress: Callable | None = None,
) -> Path:
    """Write an augmented copy of a dataset, in the same layout (offline augmentation).

    Every image of the splits in ``splits`` gets ``copies`` augmented versions
    (``STEM_augK``); other splits are copied unchanged. Each output has images, labels and
    masks. The random stream of image i, copy k in split s is seeded by ``(seed, s, i, k)``,
    so a rerun with the same seed writes the same files, in any order. The output appears
    only when complete.

    Args:
        src: anything ``open_dataset`` accepts.
        out: the new dataset folder (must not exist).
        cfg: the recipe.
        copies: augmented versions per image (>= 1).
        seed: the seed.
        splits: which splits to augment (``"val"`` too only if you know why: augmented
            validation images flatter the metrics).
        keep_originals: also copy the original images.
        progress: optional ``progress(iterable, total=..., desc=...)`` wrapper.
    """
    if copies < 1:
        raise ConfigError(f"copies must be >= 1, got {copies}")
    layout = resolve_layout(src)
    augmenter = build_augmenter(cfg)
    by_split = split_entries(layout) if not layout.unsplit else {"all": layout.entries("all")}
    names = layout.names
    out = Path(out)
    with staged_output(out) as tmp:
        channels = None
        for s_index, (split, entries) in enumerate(sorted(by_split.items())):
            split_dir = tmp if split == "all" else tmp / split
            augment = split in splits or split == "all"
            items = list(enumerate(entries))
            if progress is not None:
                items = progress(items, total=len(items), desc=f"augment {split}")
            for i, entry in items:
                if keep_originals or not augment:
                    _copy_original(entry, split_dir, len(names))
                if not augment:
                    continue
                sample = load_sample(entry, len(names), layout.channels)
                channels = channels or sample.channels
                for k in range(copies):
                    rng = np.random.default_rng([seed, s_index, i, k])
                    aug = augmenter(sample, rng)
                    write_sample(
                        split_dir,
                        f"{entry.stem}_aug{k}",
                        aug.image,
                        aug.classes,
                        aug.polygons,
                        aug.cloud_mask,
                        entry.image.suffix.lower(),
                    )
        if not layout.unsplit:
            write_dataset_yaml(tmp, list(names), channels=channels or layout.channels or 3)
    return out
