"""What is wrong with a bag, collected whole before anything is written.

An import reports every problem it finds, one line each on stderr (as ``skysense data check``
does), and fails once at the end with all of them; a problem that repeats on many messages
(every image of a wrong encoding) is listed a few times and then counted, so the list stays
readable.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from skysense.core.errors import DataError
from skysense.core.problems import Problem

#: lines listed per kind of problem before the rest is counted
SHOWN_PER_KIND = 5


class BagProblems(DataError):
    """A bag that cannot become a clip; ``problems`` holds one Problem per line.

    Args:
        path: the bag.
        problems: what is wrong, each naming the topic it is about.
    """

    def __init__(self, path: Path, problems: list[Problem]) -> None:
        self.problems = list(problems)
        super().__init__(f"{len(self.problems)} problem(s); nothing written", path)


class ProblemLog:
    """Collects problems about one bag, capping repeats of the same kind."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.problems: list[Problem] = []
        self._kinds: Counter[str] = Counter()

    def __bool__(self) -> bool:
        return bool(self.problems)

    def add(self, message: str, kind: str | None = None) -> None:
        """Record one problem; ``kind`` groups repeats (default: the message itself)."""
        key = kind or message
        self._kinds[key] += 1
        if self._kinds[key] <= SHOWN_PER_KIND:
            self.problems.append(Problem(self.path, message))

    def finish(self) -> None:
        """Raise BagProblems if anything was recorded (with the counts of hidden repeats)."""
        if not self.problems:
            return
        more = [
            Problem(self.path, f"... and {n - SHOWN_PER_KIND} more like: {key}")
            for key, n in self._kinds.items()
            if n > SHOWN_PER_KIND
        ]
        raise BagProblems(self.path, self.problems + more)
