"""YOLO segmentation label files: ``class x1 y1 x2 y2 ...`` per line, normalised to [0, 1].

The parser is strict on purpose, because a lenient one turns a typo into a wrong mask
without a word: numbers are ASCII decimals only (no ``nan``, ``inf``, ``1_0`` or non-ASCII
digits, which Python's ``float`` would take), the class id is a non-negative integer,
each line holds an even number of at least six coordinates (three points), coordinates lie
in [0, 1] up to ``COORD_TOLERANCE`` (then clipped), and a polygon with zero area is refused.
Blank lines are skipped; an empty file is an image without clouds. Lines are counted by
``\\n`` (``\\r\\n`` works), the way editors number them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.core.problems import Problem

#: how far outside [0, 1] a normalised coordinate may lie (rounding by other tools) before
#: it is an error; such values are clipped into [0, 1].
COORD_TOLERANCE = 1e-3

_INT = re.compile(r"[0-9]+\Z")
_FLOAT = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")


class LabelError(DataError):
    """A label file line that is not a valid YOLO segmentation polygon."""

    def __init__(self, message: str, path: str | Path, line: int | None = None) -> None:
        self.line = line
        where = f"{path}:{line}" if line is not None else str(path)
        super().__init__(message, None)
        self.path = Path(path)
        self.args = (f"{where}: {message}",)

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class LabelInstance:
    """One label line: a class id and its polygon.

    Attributes:
        cls: the class id.
        points: (K, 2) float, normalised (x, y) in [0, 1], K >= 3.
        line: the 1-based line it came from.
    """

    cls: int
    points: np.ndarray
    line: int


def _parse_line(
    tokens: list[str], num_classes: int | None
) -> tuple[LabelInstance | None, str | None]:
    if not _INT.match(tokens[0]):
        return None, f"class id must be a non-negative integer, got {tokens[0][:20]!r}"
    cls = int(tokens[0])
    if num_classes is not None and cls >= num_classes:
        return None, f"class id {cls} not in names (valid: 0..{num_classes - 1})"
    coords = tokens[1:]
    for tok in coords:
        if not _FLOAT.match(tok):
            return None, f"not a number: {tok[:20]!r}"
    if len(coords) % 2:
        return None, f"odd number of coordinates ({len(coords)}); expected x y pairs"
    if len(coords) < 6:
        return None, f"polygon with {len(coords) // 2} points; at least 3 are needed"
    vals = np.array([float(t) for t in coords], dtype=float)
    if not np.all(np.isfinite(vals)):
        return None, "coordinate too large to be finite"
    bad = vals[(vals < -COORD_TOLERANCE) | (vals > 1 + COORD_TOLERANCE)]
    if bad.size:
        return None, f"coordinate {bad[0]:g} outside [0, 1]"
    pts = np.clip(vals, 0.0, 1.0).reshape(-1, 2)
    x, y = pts[:, 0], pts[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    if area <= 0.0:
        return None, "polygon has zero area (all points on one line)"
    return LabelInstance(cls, pts, 0), None


def scan_labels(
    text: str, source: str | Path, num_classes: int | None = None
) -> tuple[list[LabelInstance], list[Problem]]:
    """Parse label text, collecting every problem instead of stopping at the first.

    Args:
        text: the file's contents.
        source: the file, for the problems.
        num_classes: the number of names; class ids must be below it (None: any id).

    Returns:
        The valid instances and one Problem per bad line (with its line number).
    """
    instances: list[LabelInstance] = []
    problems: list[Problem] = []
    for lineno, raw in enumerate(text.split("\n"), start=1):
        tokens = raw.split()
        if not tokens:
            continue
        inst, err = _parse_line(tokens, num_classes)
        if err is not None:
            problems.append(Problem(Path(source), err, lineno))
        else:
            assert inst is not None
            instances.append(LabelInstance(inst.cls, inst.points, lineno))
    return instances, problems


def parse_labels(
    text: str, source: str | Path, num_classes: int | None = None
) -> list[LabelInstance]:
    """Parse label text strictly (see the module docstring).

    Raises:
        LabelError: at the first bad line, naming the file and the line.
    """
    instances, problems = scan_labels(text, source, num_classes)
    if problems:
        first = problems[0]
        raise LabelError(first.message, first.file, first.line)
    return instances


def read_label_text(path: str | Path) -> str:
    """A label file's text (UTF-8, a byte-order mark allowed).

    Raises:
        DataError: unreadable or not UTF-8 text.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from exc
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"not a UTF-8 text file (byte {exc.start})", path) from exc


def read_label_file(path: str | Path, num_classes: int | None = None) -> list[LabelInstance]:
    """Read and strictly parse a label file (raises LabelError / DataError)."""
    return parse_labels(read_label_text(path), path, num_classes)
