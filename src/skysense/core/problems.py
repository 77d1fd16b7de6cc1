"""Problems found in a file, collected whole: ``data check`` lists them, readers raise the first.

One reader per format collects every problem it finds into a ``Problems`` list instead of
raising at the first, so the checker and the loader cannot disagree: the checker prints the
list (on stderr, one line each, then the count), the loader calls :meth:`Problems.raise_first`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skysense.core.errors import DataError


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a dataset, clip or bag.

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

    def error(self) -> DataError:
        """This problem as the DataError a reader raises (file in front, line in the text)."""
        text = self.message if self.line is None else f"line {self.line}: {self.message}"
        return DataError(text, self.file)


class Problems(list[Problem]):
    """A list of Problems with a shorthand to add one and to raise the first."""

    def add(self, file: str | Path, message: str, line: int | None = None) -> None:
        """Record one problem."""
        self.append(Problem(Path(file), message, line))

    def raise_first(self) -> None:
        """Raise the first problem as a DataError; nothing when the list is empty."""
        if self:
            raise self[0].error()
