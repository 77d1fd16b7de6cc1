"""Lazy segmentation datasets: ``open_dataset`` and the Sequence of Samples it returns.

Opening lists files only; each ``dataset[i]`` reads one image and its label or mask, so
memory stays flat however long a dataset is iterated. Instances come from the label file
when there is one (masks by polygon filling), otherwise from the mask file (instances are
its 8-connected components of at least ``min_area`` px, polygons by contour tracing).

Mask values (DESIGN.md): ``cloud_value`` says which mask value is cloud (default: nonzero)
and ``ignore_value`` which counts in no metric. They come from the dataset yaml, or, for a
layout without one (a pair folder, a published photograph set), from ``open_dataset``'s
arguments. With ``ignore_value`` each Sample carries ``ignore``, and ignored pixels are in
no instance: instances are traced from the cloud pixels that are not ignored (and cut out
of label-filled masks, where the entry has a mask beside its label).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import overload

import numpy as np

from skysense.core.errors import DataError
from skysense.datasets import coco
from skysense.datasets.dsyaml import check_mask_values
from skysense.datasets.labels import read_label_file
from skysense.datasets.layout import Entry, Layout, resolve_layout, split_indices
from skysense.datasets.polygons import (
    denormalize_polygon,
    mask_to_instances,
    mask_to_polygons,
    polygon_to_mask,
)
from skysense.datasets.sample import Sample
from skysense.formats.images import read_image, read_mask_values

SPLITS = ("train", "val", "all")


def _read_sized_mask(
    entry: Entry, size: tuple[int, int], cloud_value: int | None, ignore_value: int | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The entry's (cloud, ignore) maps, refused when not at its image's (H, W)."""
    cloud, ignore = read_mask_values(entry.mask, cloud_value, ignore_value)
    if cloud.shape != size:
        raise DataError(
            f"mask is {cloud.shape[1]}x{cloud.shape[0]} but its image {entry.image.name} is "
            f"{size[1]}x{size[0]}",
            entry.mask,
        )
    return cloud, ignore


def _label_instances(
    entry: Entry, num_classes: int | None, h: int, w: int
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    insts = read_label_file(entry.label, num_classes)
    polygons = [denormalize_polygon(i.points, w, h) for i in insts]
    masks = (
        np.stack([polygon_to_mask(p, h, w) for p in polygons])
        if polygons
        else np.zeros((0, h, w), bool)
    )
    return masks, polygons, np.array([i.cls for i in insts], dtype=np.int64)


def load_sample(
    entry: Entry,
    num_classes: int | None,
    channels: int | None = None,
    min_area: float = 16.0,
    epsilon_px: float = 0.0,
    *,
    cloud_value: int | None = None,
    ignore_value: int | None = None,
) -> Sample:
    """Read one entry into a Sample (see the module docstring for where instances come from).

    Args:
        entry: the files of one image.
        num_classes: class ids must be below it (None: unchecked).
        channels: 1 or 3 to convert the image to; None keeps the file's.
        min_area: minimum instance area (px²) when instances are traced from a mask.
        epsilon_px: polygon simplification (px) when tracing.
        cloud_value: the mask value that is cloud (None: nonzero).
        ignore_value: the mask value that counts in no metric; sets ``Sample.ignore``.

    Raises:
        DataError: an unreadable image, label or mask; a mask of another size than its
            image; an image with neither label nor mask; a named value on a JPEG mask.
    """
    image = read_image(entry.image, channels)
    h, w = image.shape[:2]
    cloud = ignore = None
    if entry.mask is not None and (entry.label is None or ignore_value is not None):
        cloud, ignore = _read_sized_mask(entry, (h, w), cloud_value, ignore_value)
    if entry.label is not None:
        masks, polygons, classes = _label_instances(entry, num_classes, h, w)
        if ignore is not None:
            masks &= ~ignore
    elif cloud is not None:
        masks, polygons = mask_to_instances(cloud, min_area, epsilon_px)
        classes = np.zeros(len(polygons), dtype=np.int64)
    elif entry.coco is not None:
        masks, classes, polygons = coco_instances(entry, (h, w), epsilon_px)
    else:
        raise DataError("image has neither a label file nor a mask", entry.image)
    extra: dict = {"stem": entry.stem, "split": entry.split}
    if entry.meta is not None:
        extra["meta"] = dict(entry.meta)
    return Sample(
        image=image,
        masks=masks,
        polygons=polygons,
        classes=classes,
        path=entry.image,
        mask_path=entry.mask,
        label_path=entry.label,
        extra=extra,
        ignore=ignore,
    )


def mask_values(
    layout: Layout, cloud_value: int | None = None, ignore_value: int | None = None
) -> tuple[int | None, int | None]:
    """The mask values in force: the yaml's, else those passed (for a layout without yaml).

    Raises:
        DataError: a bad value (see ``dsyaml.check_mask_values``), or a value passed that
            the dataset yaml contradicts (naming the yaml).
    """
    check_mask_values(cloud_value, ignore_value)
    where = layout.yaml.file if layout.yaml is not None else None
    out = []
    pairs = (("cloud_value", cloud_value, layout.cloud_value),
             ("ignore_value", ignore_value, layout.ignore_value))
    for key, given, declared in pairs:
        if given is not None and declared is not None and given != declared:
            raise DataError(f"{key} is {declared} here, but {key}={given} was passed", where)
        out.append(declared if declared is not None else given)
    return check_mask_values(out[0], out[1], where)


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
        cloud_value, ignore_value: the mask values in force (see the module docstring).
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
        cloud_value: int | None = None,
        ignore_value: int | None = None,
    ) -> None:
        self.entries = list(entries)
        self.names = list(names)
        self.root = Path(root)
        self.layout = layout
        self.min_area = float(min_area)
        self.epsilon_px = float(epsilon_px)
        self.cloud_value, self.ignore_value = check_mask_values(cloud_value, ignore_value)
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
                self.cloud_value,
                self.ignore_value,
            )
        entry = self.entries[index]
        return load_sample(entry, len(self.names), self.channels, self.min_area, self.epsilon_px,
                           cloud_value=self.cloud_value, ignore_value=self.ignore_value)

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
    cloud_value: int | None = None,
    ignore_value: int | None = None,
) -> SegmentationDataset:
    """Open a dataset lazily.

    Args:
        path: a dataset yaml, a folder holding one, a folder with ``train/``/``val/``, a
            pair folder (``images/`` + ``masks/``/``labels/``, e.g. ``full_hd_mladc``), or a
            published photograph set (``images/`` + ``GTmaps/``: SWIMSEG, SWINSEG,
            SWINySEG; ``images/`` + ``2GT/``: HYTA).
        split: ``"train"``, ``"val"`` or ``"all"``. Pair folders and photograph sets have
            no split on disk: they are split on the fly, ``val_frac`` to validation, by
            ``seed`` (the paper's 70:30 by default; ``skysense data split`` writes the same
            split).
        val_frac: validation share for pair folders.
        seed: split seed for pair folders.
        min_area: minimum instance area (px²) when instances are traced from masks (specks
            below it are in no instance; 1 keeps every cloud pixel).
        cloud_value: the mask value that is cloud, for a layout without a dataset yaml
            (None: the yaml's, else nonzero is cloud).
        ignore_value: the mask value that counts in no metric, likewise.

    Raises:
        DataError: see ``resolve_layout``; an unknown split; a bad or contradicted
            ``cloud_value`` / ``ignore_value``.

    Examples:
        >>> ds = open_dataset("MLAD-C/augmented_mladc/mladc.yaml", "val")  # doctest: +SKIP
        >>> sample = ds[0]; sample.masks.shape  # doctest: +SKIP
        >>> swimseg = open_dataset("swimseg", "all")  # doctest: +SKIP
        >>> swimseg[0].extra["meta"]["Date"]  # doctest: +SKIP
        '20131023'
    """
    if split not in SPLITS:
        raise DataError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    layout = resolve_layout(path)
    values = mask_values(layout, cloud_value, ignore_value)
    if layout.unsplit:
        everything = layout.entries("all")
        if split == "all":
            entries = everything
        else:
            is_val = split_indices(len(everything), val_frac, seed)
            entries = [e for e, v in zip(everything, is_val, strict=True) if v == (split == "val")]
    else:
        entries = layout.entries(split)
    return SegmentationDataset(
        entries, layout.names, layout.root, layout.channels, layout, min_area=min_area,
        cloud_value=values[0], ignore_value=values[1],
    )
