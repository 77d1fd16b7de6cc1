"""The unit of a dataset or clip check: one problem, in one file, optionally at one line."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a dataset or clip.

    Attributes:
        file: the file (or folder) the problem is in.
        message: what is wrong, in words a user can act on.
        line: the 1-based line in a text file (label file, meta.csv), where it applies.
    """

    file: Path
    message: str
    line: int | None = None

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line is not None else f"{self.file}"
        return f"{where}: {self.message}"
