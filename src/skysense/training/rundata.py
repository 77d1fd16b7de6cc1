"""Opening a dataset for training: check it, open both splits, read names and channels."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from skysense.core.errors import DataError
from skysense.datasets.sample import Sample
from skysense.training.data import Head

SHOWN_PROBLEMS = 5


@dataclass
class TrainingData:
    """The two splits (lazy), the class names and the image channels."""

    train: Sequence[Sample]
    val: Sequence[Sample]
    names: tuple[str, ...]
    channels: int


def open_training_data(
    path: str | Path, max_images: int = 0, max_val_images: int = 0
) -> TrainingData:
    """Check the dataset and open it, or raise DataError naming its first problems.

    Channels: the dataset yaml's ``channels`` when given, else those of the first training image.
    """
    from skysense.datasets import check_dataset, open_dataset
    from skysense.datasets.layout import resolve_layout

    path = Path(path)
    problems = check_dataset(path)
    if problems:
        shown = "; ".join(str(p) for p in problems[:SHOWN_PROBLEMS])
        more = (
            f" (and {len(problems) - SHOWN_PROBLEMS} more)"
            if len(problems) > SHOWN_PROBLEMS
            else ""
        )
        raise DataError(
            f"dataset fails its check ({len(problems)} problems; run 'skysense data check'): "
            f"{shown}{more}",
            path,
        )
    layout = resolve_layout(path)
    train = Head(open_dataset(path, "train"), max_images)
    val = Head(open_dataset(path, "val"), max_val_images)
    if len(train) == 0 or len(val) == 0:
        raise DataError(
            f"training needs images in both splits (train: {len(train)}, val: {len(val)})", path
        )
    channels = layout.channels or train[0].channels
    return TrainingData(train, val, tuple(layout.names), int(channels))
