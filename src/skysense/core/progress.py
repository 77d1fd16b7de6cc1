"""The one progress bar of every long command: on stderr, and only where a person watches.

A bar redrawn with carriage returns turns a CI log or a file into hundreds of lines, so it
is drawn only when stderr is a terminal (``SKYSENSE_PROGRESS=1`` forces it on, ``=0`` off).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


def progress_enabled() -> bool:
    """Whether bars are drawn: stderr is a terminal, unless ``SKYSENSE_PROGRESS`` says."""
    forced = os.environ.get("SKYSENSE_PROGRESS", "").strip()
    if forced in ("0", "1"):
        return forced == "1"
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stream
        return False


def progress_bar(total: int | None = None, desc: str = "", unit: str = "it") -> Any:
    """A tqdm bar for manual updates (``bar.update(1)``); a silent one when disabled."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                mininterval=0.5, disable=not progress_enabled())


def progress(
    items: Iterable[T], total: int | None = None, desc: str = "", unit: str = "it"
) -> Iterator[T]:
    """``items`` with a bar (see :func:`progress_bar`); just ``items`` when disabled."""
    if not progress_enabled():
        yield from items
        return
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    bar = progress_bar(total, desc, unit)
    try:
        for item in items:
            yield item
            bar.update(1)
    finally:
        bar.close()
