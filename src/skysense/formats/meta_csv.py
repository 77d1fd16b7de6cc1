"""``meta.csv``: read once, every problem collected with its line (DESIGN.md "Clips").

The rules ``data check`` and ``read_clip`` share: a UTF-8 file (a byte-order mark is allowed),
a header row (cells stripped of spaces) with the required columns in any order (extra columns
are kept and ignored), ``frame`` a unique non-negative integer, ``t`` strictly increasing.
An empty cell or ``nan`` is allowed (the pipeline skips and counts such frames); any other
cell of a required column that is not a finite number (text, ``inf``, ``1e309``) is a problem,
and so is a frame number beyond ``MAX_FRAME``. Positions and angles must lie in their possible
ranges, and a position may not jump between two frames far beyond the clip's speed.
"""

from __future__ import annotations

import csv
import itertools
import math
import statistics
from pathlib import Path

from skysense.core.problems import Problems
from skysense.formats.ranges import META_RANGES, out_of_range

META_COLUMNS = (
    "frame", "t", "lat", "lon", "alt", "roll", "pitch", "yaw", "pan", "tilt", "gimbal_roll",
)
#: a step is a jump when it is this much longer than the clip's median speed allows ...
JUMP_FACTOR = 4.0
#: ... plus this speed (m/s, GNSS noise at a high frame rate) ...
JUMP_SLACK_MS = 100.0
#: ... and longer than this (m): a few metres of noise between close frames are no jump
JUMP_MIN_M = 50.0
_EARTH_M_PER_DEG = 111_320.0
#: the largest frame number (names frames/{frame:06d}.png; a billion frames is three years at
#: 10 fps): a larger one is a corrupt cell, and its file name could exceed the system's limit
MAX_FRAME = 999_999_999


def _cell(text: str) -> float | None:
    """A cell as a float; NaN when empty or ``nan``; None when it is not a number."""
    text = text.strip()
    if not text:
        return math.nan
    try:
        return float(text)
    except ValueError:
        return None


class _Scan:
    """Row-by-row checks; keeps the parsed rows and the line of each."""

    def __init__(self, path: Path, header: list[str], probs: Problems) -> None:
        self.path, self.header, self.probs = path, header, probs
        self.rows: list[dict[str, float]] = []
        self.lines: list[int] = []
        self.seen: dict[int, int] = {}
        self.last_t, self.last_line = -math.inf, 0

    def row(self, cells: list[str], lineno: int) -> None:
        if len(cells) < len(self.header):
            self.probs.add(self.path, f"{len(cells)} cells, the header has {len(self.header)}",
                           lineno)
            return
        row: dict[str, float] = {}
        for key, text in zip(self.header, cells, strict=False):
            v = _cell(text)
            if v is None and key in META_COLUMNS:
                self.probs.add(self.path, f"{key} is not a number: {text.strip()[:20]!r}", lineno)
            row[key] = math.nan if v is None else v
            if key in META_RANGES and (msg := out_of_range(key, row[key], META_RANGES[key])):
                self.probs.add(self.path, msg, lineno)
                row[key] = math.nan  # reported; kept out of the jump check's arithmetic
            elif key == "t" and math.isinf(row[key]):
                self.probs.add(self.path, f"t {row[key]} is not finite", lineno)
                row[key] = math.nan
        if not self._frame(row, cells[self.header.index("frame")], lineno):
            return
        t = row["t"]
        if math.isfinite(t):
            if t <= self.last_t:
                self.probs.add(self.path, f"time {t:g} does not increase "
                               f"(line {self.last_line}: {self.last_t:g})", lineno)
            self.last_t, self.last_line = t, lineno
        self.rows.append(row)
        self.lines.append(lineno)

    def _frame(self, row: dict[str, float], text: str, lineno: int) -> bool:
        f = row["frame"]
        if not math.isfinite(f) or f != int(f) or not 0 <= f <= MAX_FRAME:
            self.probs.add(self.path, f"frame must be a non-negative integer up to "
                           f"{MAX_FRAME:,}, got {text.strip()!r:.20}", lineno)
            return False
        row["frame"] = int(f)
        if int(f) in self.seen:
            self.probs.add(self.path, f"frame {int(f)} repeated (first on line "
                           f"{self.seen[int(f)]})", lineno)
        self.seen.setdefault(int(f), lineno)
        return True


def jump_problems(rows: list[dict[str, float]], lines: list[int], path: Path,
                  probs: Problems) -> None:
    """Name every step between consecutive usable rows that is far beyond the clip's speed.

    Positions are local east/north/up metres (equirectangular about the first row: exact
    enough to tell a 10 km jump from 25 m of flight).
    """
    usable = [(r, ln) for r, ln in zip(rows, lines, strict=True)
              if all(math.isfinite(r[k]) for k in ("t", "lat", "lon", "alt"))]
    if len(usable) < 3:
        return
    lat0 = math.radians(usable[0][0]["lat"])
    steps = []
    for (a, _), (b, ln) in itertools.pairwise(usable):
        dn = (b["lat"] - a["lat"]) * _EARTH_M_PER_DEG
        de = (b["lon"] - a["lon"]) * _EARTH_M_PER_DEG * math.cos(lat0)
        d = math.sqrt(dn * dn + de * de + (b["alt"] - a["alt"]) ** 2)
        steps.append((d, b["t"] - a["t"], a, b, ln))
    speeds = [d / dt for d, dt, *_ in steps if dt > 0]
    if not speeds:
        return
    median = statistics.median(speeds)
    for d, dt, a, b, ln in steps:
        if dt > 0 and d > JUMP_MIN_M and d / dt > JUMP_FACTOR * median + JUMP_SLACK_MS:
            probs.add(path, f"frame {b['frame']}: position jumps {d:,.0f} m from frame "
                      f"{a['frame']} in {dt:g} s ({d / dt:,.0f} m/s; the clip's median speed "
                      f"is {median:,.0f} m/s)", ln)


def scan_meta_csv(path: Path, probs: Problems) -> tuple[list[dict[str, float]], list[int]]:
    """Read meta.csv into rows (floats; ``frame`` an int) and their line numbers.

    Every problem goes to ``probs``; rows with a bad frame number are left out.
    """
    first = len(probs)
    if not path.is_file():
        probs.add(path, "meta.csv missing")
        return [], []
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            if not header:
                probs.add(path, "empty file: a header row is required", 1)
                return [], []
            missing = [c for c in META_COLUMNS if c not in header]
            if missing:
                probs.add(path, f"missing columns {', '.join(missing)} "
                          f"(header: {','.join(header)})", 1)
                return [], []
            scan = _Scan(path, header, probs)
            for lineno, cells in enumerate(reader, start=2):
                if any(c.strip() for c in cells):
                    scan.row(cells, lineno)
    except UnicodeDecodeError:
        probs.add(path, "not a UTF-8 text file")
        return [], []
    except (OSError, csv.Error) as exc:
        probs.add(path, f"cannot read: {exc}")
        return [], []
    if not scan.rows and len(probs) == first:
        probs.add(path, "no rows")
    jump_problems(scan.rows, scan.lines, path, probs)
    return scan.rows, scan.lines


def read_meta_csv(path: Path) -> list[dict[str, float]]:
    """The rows of a meta.csv (see :func:`scan_meta_csv`); raises the first problem."""
    probs = Problems()
    rows, _ = scan_meta_csv(Path(path), probs)
    probs.raise_first()
    return rows
