"""``skysense data split``: a deterministic train/val split written as a new dataset.

All images of the source (every split of a yaml dataset, a pair folder, or a photograph
set) are pooled, ordered by stem, and ``round(n * val_frac)`` of them go to ``val/`` by a
permutation from ``np.random.default_rng(seed)`` (``layout.split_indices``, the same rule
``open_dataset`` applies to pair folders on the fly). With ``group_by`` (metadata.csv
columns, e.g. ``Date``) whole groups move instead: see :func:`group_split_indices`. Images
taken minutes apart on one day look alike, so a per-image split of SWIMSEG leaks near
duplicates into validation; a split by ``Date`` does not.

Files are copied byte for byte, or symlinked (``link=True``, absolute targets) to save
space; the image's label and mask files go with it (a ground-truth map is renamed
``masks/STEM.*``, so that it pairs in the new layout), and a ``metadata.csv`` is copied to
the new root. The output appears only when complete.
"""

from __future__ import annotations

import itertools
import os
import shutil
from collections.abc import Callable, Hashable, Sequence
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.datasets.convert import _dataset_channels
from skysense.datasets.layout import Entry, Layout, resolve_layout, split_indices
from skysense.datasets.loader import mask_values
from skysense.datasets.metadata import METADATA_NAME, group_keys
from skysense.datasets.writers import staged_output, write_dataset_yaml


def group_split_indices(groups: Sequence[Hashable], val_frac: float, seed: int) -> np.ndarray:
    """A deterministic train/val assignment that keeps each group on one side.

    The rule: the distinct groups are sorted (so the file order does not matter), permuted
    by ``np.random.default_rng(seed).permutation``, and taken in that order into
    validation, whole, while validation holds fewer than ``round(n * val_frac)`` items. The
    last group taken may overshoot the target; no group is ever split.

    Args:
        groups: (n,) one sortable group key per item (e.g. a ``(Date,)`` tuple).
        val_frac: the validation share of items, in [0, 1].
        seed: the permutation seed.

    Returns:
        (n,) bool, True = validation.

    Raises:
        DataError: ``val_frac`` outside [0, 1].
    """
    if not 0.0 <= val_frac <= 1.0:
        raise DataError(f"val_frac must be in [0, 1], got {val_frac}")
    n = len(groups)
    target = round(n * val_frac)
    distinct = sorted(set(groups))
    sizes = {g: 0 for g in distinct}
    for g in groups:
        sizes[g] += 1
    chosen: set = set()
    taken = 0
    for i in np.random.default_rng(seed).permutation(len(distinct)):
        if taken >= target:
            break
        chosen.add(distinct[i])
        taken += sizes[distinct[i]]
    return np.fromiter((g in chosen for g in groups), bool, count=n)


def _groups(layout: Layout, entries: list[Entry], columns: Sequence[str]) -> list[tuple]:
    """Each entry's group key, or a DataError naming metadata.csv (or the image)."""
    meta = layout.metadata
    if meta is None:
        raise DataError(f"--group-by needs a {METADATA_NAME} here (one row per image)",
                        layout.root)
    if meta.problems:
        raise meta.problems[0].error()
    keys = group_keys([e.meta for e in entries], columns, meta)
    for e, k in zip(entries, keys, strict=True):
        if k is None:
            raise DataError(f"{e.image.name} has no row; every image needs one to be grouped",
                            meta.file)
    return keys  # type: ignore[return-value]


def _place(src: Path, dst: Path, link: bool) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    if link:
        os.symlink(src.resolve(), dst)
    else:
        shutil.copyfile(src, dst)


def _pooled_entries(layout: Layout) -> list[Entry]:
    entries = sorted(layout.entries("all"), key=lambda e: (e.stem, str(e.image)))
    for a, b in itertools.pairwise(entries):
        if a.stem == b.stem:
            raise DataError(
                f"duplicate stem '{a.stem}' (also {a.image}); rename one before splitting", b.image
            )
    return entries


def split_dataset(
    src: str | Path,
    out: str | Path,
    val_frac: float = 0.3,
    seed: int = 0,
    link: bool = False,
    progress: Callable | None = None,
    *,
    group_by: Sequence[str] | None = None,
    cloud_value: int | None = None,
    ignore_value: int | None = None,
) -> Path:
    """Write ``out/train`` and ``out/val`` (images, labels, masks) and ``out/dataset.yaml``.

    Args:
        src: anything ``open_dataset`` accepts.
        out: the new dataset folder (must not exist).
        val_frac: the validation share, in [0, 1] (default 0.3: the paper's 70:30).
        seed: the split seed.
        link: symlink the files instead of copying them.
        progress: optional ``progress(iterable, total=..., desc=...)`` wrapper.
        group_by: metadata.csv columns whose values keep images together (``["Date"]``:
            one day never straddles train and val); None splits image by image.
        cloud_value: the source's cloud mask value, for a layout without yaml; written to
            the new dataset.yaml (the masks are copied unchanged).
        ignore_value: the source's ignored mask value, likewise.

    Raises:
        DataError: duplicate stems across the pooled source, a bad ``val_frac``, ``out``
            exists; with ``group_by``: no metadata.csv, one that does not parse, an unknown
            column (the message lists the columns), an image without a row.
    """
    layout = resolve_layout(src)
    cloud_value, ignore_value = mask_values(layout, cloud_value, ignore_value)
    entries = _pooled_entries(layout)
    if group_by is not None:
        is_val = group_split_indices(_groups(layout, entries, group_by), val_frac, seed)
    else:
        is_val = split_indices(len(entries), val_frac, seed)
    out = Path(out)
    with staged_output(out) as tmp:
        channels = _dataset_channels(layout, entries)
        pairs = list(zip(entries, is_val, strict=True))
        items = pairs if progress is None else progress(pairs, total=len(pairs), desc="split")
        for entry, val in items:
            split_dir = tmp / ("val" if val else "train")
            _place(entry.image, split_dir / "images" / entry.image.name, link)
            if entry.label is not None:
                _place(entry.label, split_dir / "labels" / f"{entry.stem}.txt", link)
            if entry.mask is not None:
                _place(entry.mask, split_dir / "masks" / f"{entry.stem}{entry.mask.suffix}", link)
        for split in ("train", "val"):
            (tmp / split / "images").mkdir(parents=True, exist_ok=True)
        write_dataset_yaml(tmp, list(layout.names), channels=channels,
                           cloud_value=cloud_value, ignore_value=ignore_value)
        if layout.metadata is not None:
            shutil.copyfile(layout.metadata.file, tmp / METADATA_NAME)
    return out
