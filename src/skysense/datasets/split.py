"""``skysense data split``: a deterministic train/val split written as a new dataset.

All images of the source (every split of a yaml dataset, or a pair folder) are pooled,
ordered by stem, and ``round(n * val_frac)`` of them go to ``val/`` by a permutation from
``np.random.default_rng(seed)`` (``layout.split_indices``, the same rule ``open_dataset``
applies to pair folders on the fly). Files are copied byte for byte, or symlinked
(``link=True``, absolute targets) to save space; the image's label and mask files go with
it. The output appears only when complete.
"""

from __future__ import annotations

import itertools
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from skysense.core.errors import DataError
from skysense.datasets.convert import _dataset_channels
from skysense.datasets.layout import resolve_layout, split_indices
from skysense.datasets.writers import staged_output, write_dataset_yaml


def _place(src: Path, dst: Path, link: bool) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    if link:
        os.symlink(src.resolve(), dst)
    else:
        shutil.copyfile(src, dst)


def split_dataset(
    src: str | Path,
    out: str | Path,
    val_frac: float = 0.3,
    seed: int = 0,
    link: bool = False,
    progress: Callable | None = None,
) -> Path:
    """Write ``out/train`` and ``out/val`` (images, labels, masks) and ``out/dataset.yaml``.

    Args:
        src: anything ``open_dataset`` accepts.
        out: the new dataset folder (must not exist).
        val_frac: the validation share, in [0, 1] (default 0.3: the paper's 70:30).
        seed: the split seed.
        link: symlink the files instead of copying them.
        progress: optional ``progress(iterable, total=..., desc=...)`` wrapper.

    Raises:
        DataError: duplicate stems across the pooled source, a bad ``val_frac``, ``out`` exists.
    """
    layout = resolve_layout(src)
    entries = sorted(layout.entries("all"), key=lambda e: (e.stem, str(e.image)))
    for a, b in itertools.pairwise(entries):
        if a.stem == b.stem:
            raise DataError(
                f"duplicate stem '{a.stem}' (also {a.image}); rename one before splitting", b.image
            )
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
                _place(entry.mask, split_dir / "masks" / entry.mask.name, link)
        for split in ("train", "val"):
            (tmp / split / "images").mkdir(parents=True, exist_ok=True)
        write_dataset_yaml(tmp, list(layout.names), channels=channels)
    return out
