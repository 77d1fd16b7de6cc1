"""Lazy segmentation datasets: ``open_dataset`` and the Sequence of Samples it returns.

Opening lists files only; each ``dataset[i]`` reads one image and its label or mask, so
memory stays flat however long a dataset is iterated. Instances come from the label file
when there is one (masks by polygon filling), otherwise from the mask file (instances are
its 8-connected components of at least ``min_area`` px, polygons by contour tracing).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import overload

import numpy as np

from skysense.core.errors import DataError
from skysense.datasets import coco
from skysense.datasets.labels import read_label_file
from skysense.datasets.layout import Entry, Layout, resolve_layout, split_indices
from skysense.datasets.polygons import (
    denormalize_polygon,
    mask_to_instances,
    mask_to_polygons,
    polygon_to_mask,
)
from skysense.datasets.sample import Sample
from skysense.formats.images import read_image, read_mask

SPLITS = ("train", "val", "all")


def load_sample(
    entry: Entry,
    num_classes: int | None,
    channels: int | None = None,
    min_area: float = 16.0,
    epsilon_px: float = 0.0,
) -> Sample:
    """Read one entry into a Sample (see the module docstring for where instances come from).

    Raises:
        DataError: an unreadable image, label or mask; a mask of another size than its
            image; an image with neither label nor mask.
    """
    image = read_image(entry.image, channels)
    h, w = image.shape[:2]
    if entry.label is not None:
        insts = read_label_file(entry.label, num_classes)
        polygons = [denormalize_polygon(i.points, w, h) for i in insts]
        masks = (
            np.stack([polygon_to_mask(p, h, w) for p in polygons])
            if polygons
            else np.zeros((0, h, w), bool)
        )
        classes = np.array([i.cls for i in insts], dtype=np.int64)
    elif entry.mask is not None:
        m = read_mask(entry.mask)
        if m.shape != (h, w):
            raise DataError(
                f"mask is {m.shape[1]}x{m.shape[0]} but its image {entry.image.name} is {w}x{h}",
                entry.mask,
            )
        masks, polygons = mask_to_instances(m, min_area, epsilon_px)
        classes = np.zeros(len(polygons), dtype=np.int64)
    elif entry.coco is not None:
        masks, classes, polygons = coco_instances(entry, (h, w), epsilon_px)
    else:
        raise DataError("image has neither a label file nor a mask", entry.image)
    return Sample(
        image=image,
        masks=masks,
        polygons=polygons,
        classes=classes,
        path=entry.image,
        mask_path=entry.mask,
        label_path=entry.label,
        extra={"stem": entry.stem, "split": entry.split},
    )


def coco_instances(
    entry: Entry, size: tuple[int, int], epsilon_px: float = 0.0
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """A COCO entry's instance masks, class ids and traced polygons (one per annotation).

    Raises:
        DataError: an undecodable segmentation, or an image of another size than its record.
    """
    ann_file, image_id = entry.coco
    masks, classes = coco.instance_masks(coco.read_index(ann_file), image_id)
    if masks.shape[1:] != size:
        raise DataError(f"image is {size[1]}x{size[0]} but its COCO record says "
                        f"{masks.shape[2]}x{masks.shape[1]}", entry.image)
    polygons = []
    for m in masks:  # the largest traced region stands for the instance in the YOLO view
        polys = mask_to_polygons(m, min_area=0.0, epsilon_px=epsilon_px)
        polygons.append(max(polys, key=len) if polys else np.zeros((0, 2)))
    return masks, classes, polygons


class SegmentationDataset(Sequence[Sample]):
    """A lazy, indexable dataset of Samples.

    Attributes:
        root: the dataset folder.
        names: class names (index = class id).
        entries: the files behind each index.
        layout: what the path held (kind, notes), for tools that care.
        min_area: minimum instance area in px² when instances come from masks.
    """

    def __init__(
        self,
        entries: list[Entry],
        names: Sequence[str],
        root: Path,
        channels: int | None = None,
        layout: Layout | None = None,
        min_area: float = 16.0,
        epsilon_px: float = 0.0,
    ) -> None:
        self.entries = list(entries)
        self.names = list(names)
        self.root = Path(root)
        self.layout = layout
        self.min_area = float(min_area)
        self.epsilon_px = float(epsilon_px)
        self._channels = channels

    @property
    def channels(self) -> int:
        """1 or 3: the yaml's ``channels``, else the first image's (every sample is converted
        to it: grey replicated to BGR, or BGR to grey)."""
        if self._channels is None:
            if not self.entries:
                return 3
            self._channels = 1 if read_image(self.entries[0].image).ndim == 2 else 3
        return self._channels

    @property
    def image_paths(self) -> list[Path]:
        """The image file of each index."""
        return [e.image for e in self.entries]

    def __len__(self) -> int:
        return len(self.entries)

    @overload
    def __getitem__(self, index: int) -> Sample: ...
    @overload
    def __getitem__(self, index: slice) -> SegmentationDataset: ...

    def __getitem__(self, index: int | slice) -> Sample | SegmentationDataset:
        if isinstance(index, slice):
            return SegmentationDataset(
                self.entries[index],
                self.names,
                self.root,
                self._channels,
                self.layout,
                self.min_area,
                self.epsilon_px,
            )
        entry = self.entries[index]
        return load_sample(entry, len(self.names), self.channels, self.min_area, self.epsilon_px)

    def __iter__(self) -> Iterator[Sample]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        return f"SegmentationDataset({self.root}, {len(self)} images, names={self.names})"


def open_dataset(
    path: str | Path,
    split: str = "train",
    *,
    val_frac: float = 0.3,
    seed: int = 0,
    min_area: float = 16.0,
) -> SegmentationDataset:
    """Open a dataset lazily.

    Args:
        path: a dataset yaml, a folder holding one, a folder with ``train/``/``val/``, or a
            pair folder (``images/`` + ``masks/``/``labels/``, e.g. ``full_hd_mladc``).
        split: ``"train"``, ``"val"`` or ``"all"``. Pair folders have no split on disk:
            they are split on the fly, ``val_frac`` to validation, by ``seed`` (the paper's
            70:30 by default; ``skysense data split`` writes the same split).
        val_frac: validation share for pair folders.
        seed: split seed for pair folders.
        min_area: minimum instance area (px²) when instances are traced from masks.

    Raises:
        DataError: see ``resolve_layout``; an unknown split.

    Example:
        >>> ds = open_dataset("MLAD-C/augmented_mladc/mladc.yaml", "val")  # doctest: +SKIP
        >>> sample = ds[0]; sample.masks.shape  # doctest: +SKIP
    """
    if split not in SPLITS:
        raise DataError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    layout = resolve_layout(path)
    if layout.kind == "pairs":
        everything = layout.entries("all")
        if split == "all":
            entries = everything
        else:
            is_val = split_indices(len(everything), val_frac, seed)
            entries = [e for e, v in zip(everything, is_val, strict=True) if v == (split == "val")]
    else:
        entries = layout.entries(split)
    return SegmentationDataset(
        entries, layout.names, layout.root, layout.channels, layout, min_area=min_area
    )
