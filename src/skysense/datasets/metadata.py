"""``metadata.csv`` beside a dataset's images: one row per image, for grouping and reports.

SWIMSEG, SWINSEG and SWINySEG ship one (SWIMSEG's header is
``Number,Date,Time,Fnumber,ShutterSpeed,ISO,Elevation,Azimuth``). The rules, so that a split
by day is reproducible:

- a header row is required; column names are stripped and must be unique and non-empty;
- every other non-blank row has exactly as many fields as the header;
- the **first column names the image** (SWIMSEG's ``Number`` ``0001`` is the stem of
  ``images/0001.png``); its values must be unique. A row pairs with an image whose stem
  equals the value, or the value's own stem (``0001.png``), or, for digit-only stems and
  values, the same number (``1`` pairs with ``0001``);
- values are kept as strings, whitespace stripped (``Date`` ``20131023`` stays a string,
  so grouping never depends on number parsing).

A row that pairs with no image is a problem (a misnumbered file); an image without a row
is only a note, since the file is optional and training does not need it.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from skysense.core.errors import DataError
from skysense.core.problems import Problem, Problems

METADATA_NAME = "metadata.csv"


@dataclass(frozen=True)
class Metadata:
    """A parsed metadata.csv.

    Attributes:
        file: the csv file.
        columns: the header's column names; ``columns[0]`` names the image.
        rows: key (first-column value) -> the row as ``column -> value``.
        lines: key -> the row's 1-based line in the file.
        problems: what does not parse (empty file, short rows, duplicate keys ...).
    """

    file: Path
    columns: tuple[str, ...]
    rows: dict[str, dict[str, str]] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict)
    problems: tuple[Problem, ...] = ()


def _header(first: list[str], path: Path, probs: Problems) -> tuple[str, ...]:
    cols = tuple(c.strip() for c in first)
    if any(not c for c in cols):
        probs.add(path, f"empty column name in the header ({','.join(cols)})", 1)
    dup = sorted({c for c in cols if c and cols.count(c) > 1})
    if dup:
        probs.add(path, f"duplicate column {', '.join(dup)} in the header", 1)
    return cols


def parse_metadata(text: str, path: str | Path) -> Metadata:
    """Parse metadata.csv text (see the module docstring); problems are collected, not raised."""
    path = Path(path)
    probs = Problems()
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        records = [(reader.line_num, row) for row in reader]
    except csv.Error as exc:
        probs.add(path, f"not a CSV file ({exc})", reader.line_num)
        return Metadata(path, (), problems=tuple(probs))
    records = [(n, r) for n, r in records if any(v.strip() for v in r)]
    if not records:
        probs.add(path, "empty: expected a header row (e.g. Number,Date,Time) and one row "
                  "per image")
        return Metadata(path, (), problems=tuple(probs))
    cols = _header(records[0][1], path, probs)
    rows: dict[str, dict[str, str]] = {}
    lines: dict[str, int] = {}
    for line, raw in records[1:]:
        if len(raw) != len(cols):
            probs.add(path, f"{len(raw)} fields but the header has {len(cols)} "
                      f"({','.join(cols)})", line)
            continue
        row = {c: v.strip() for c, v in zip(cols, raw, strict=True)}
        key = row[cols[0]]
        if not key:
            probs.add(path, f"empty {cols[0]} (the first column names the image)", line)
        elif key in rows:
            probs.add(path, f"{cols[0]} {key!r} also on line {lines[key]}", line)
        else:
            rows[key], lines[key] = row, line
    return Metadata(path, cols, rows, lines, tuple(probs))


def read_metadata(path: str | Path) -> Metadata:
    """Read and parse a metadata.csv; an unreadable file is a problem, not an exception."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        return Metadata(path, (), problems=(Problem(path, f"cannot read: {exc.strerror or exc}"),))
    except UnicodeDecodeError:
        return Metadata(path, (), problems=(Problem(path, "not a UTF-8 text file"),))
    return parse_metadata(text, path)


def _number(s: str) -> int | None:
    return int(s) if s.isascii() and s.isdigit() else None


def match_rows(meta: Metadata, stems: Iterable[str]) -> tuple[dict[str, str], list[Problem]]:
    """Pair image stems with metadata rows (the first-column rule of the module docstring).

    Returns:
        ``(stem -> key, problems)``: the key of each stem that has a row, and one problem per
        row that pairs with no image.
    """
    by_stem = {Path(k).stem: k for k in meta.rows}
    by_number = {n: k for k in meta.rows if (n := _number(k)) is not None}
    found: dict[str, str] = {}
    for stem in stems:
        key = stem if stem in meta.rows else by_stem.get(stem)
        if key is None and (n := _number(stem)) is not None:
            key = by_number.get(n)
        if key is not None:
            found[stem] = key
    used = set(found.values())
    first = meta.columns[0] if meta.columns else "key"
    problems = [
        Problem(meta.file, f"row names no image: {first} {k!r} (no images/{k}.*)", meta.lines[k])
        for k in meta.rows
        if k not in used
    ]
    return found, problems


def group_keys(
    rows: Iterable[dict[str, str] | None], columns: Iterable[str], meta: Metadata
) -> list[tuple[str, ...] | None]:
    """The group of each row: its values in ``columns`` (None for an image without a row).

    Raises:
        DataError: a column not in the header; the message names metadata.csv and lists the
            columns.
    """
    columns = tuple(columns)
    unknown = [c for c in columns if c not in meta.columns]
    if unknown or not columns:
        what = f"unknown column {', '.join(map(repr, unknown))}" if unknown else "no column"
        raise DataError(f"{what} to group by; the columns are {', '.join(meta.columns)}",
                        meta.file)
    return [None if r is None else tuple(r[c] for c in columns) for r in rows]
