"""Where a clip's truth volumes are at a time: the scoring's knowledge, not the estimator's.

clip.yaml may say how its truth boxes move (``wind_ned``, m/s, all boxes alike, or
``truth_motion``: a CSV file with each box's offset and velocity at every frame time) and when
``truth.yaml`` holds (``sim.truth_time_s``, written by a renderer). Only the scoring reads
these (DESIGN.md "Clips"): the estimator in ``skysense.inference`` knows wind only through its
own configuration, so this lives here, beside the other estimation metrics.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.formats.clip_types import Clip


def truth_drift(
    extra: Mapping[str, object], source: str | Path = "clip.yaml"
) -> tuple[np.ndarray, float]:
    """The truth boxes' drift (m/s, NED) and the time (s) truth.yaml refers to.

    Args:
        extra: clip.yaml's keys beyond the format's (``ClipInfo.extra``).
        source: the file, for the error.

    Returns:
        ``(wind_ned, t0)``; no drift (zeros, 0) when the clip says nothing.

    Raises:
        DataError: ``wind_ned`` or ``sim.truth_time_s`` is not numeric.
    """
    wind = extra.get("wind_ned")
    sim = extra.get("sim")
    t0 = sim.get("truth_time_s", 0.0) if isinstance(sim, dict) else 0.0
    try:
        w = np.asarray(wind, float).reshape(3) if wind is not None else np.zeros(3)
        t0 = float(t0)
    except (TypeError, ValueError):
        raise DataError(f"wind_ned must be three numbers, got {wind!r}", source) from None
    return (w if np.all(np.isfinite(w)) else np.zeros(3)), t0


#: truth_motion.csv's columns: each truth box's offset from its truth.yaml position (m) and
#: its drift velocity (m/s), NED, at every frame time
TRUTH_MOTION_COLUMNS = ("t", "cloud", "north_m", "east_m", "down_m", "vn_ms", "ve_ms", "vd_ms")


@dataclass(frozen=True)
class TruthMotion:
    """How each truth box moves: from truth_motion.csv, or all with ``wind_ned`` without one.

    Attributes:
        names: the clouds, in truth.yaml's order (C of them).
        times: per cloud, (T_c,) strictly increasing times, s; None for the wind fallback.
        offsets: per cloud, (T_c, 3) offsets from the truth.yaml box, NED m.
        velocities: per cloud, (T_c, 3) drift velocities, NED m/s.
        wind: (3,) the fallback's common drift, m/s.
        t0: the fallback's time of truth.yaml, s.
        stated: whether the clip states the motion (a file or ``wind_ned``); False where it
            says nothing and the boxes are taken to stand still.
    """

    names: tuple[str, ...]
    times: tuple[np.ndarray, ...] | None = None
    offsets: tuple[np.ndarray, ...] = ()
    velocities: tuple[np.ndarray, ...] = ()
    wind: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t0: float = 0.0
    stated: bool = True

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Every box's offset (C, 3), m, and drift velocity (C, 3), m/s, at time ``t``.

        Between the file's times both are interpolated linearly; before its first and after
        its last time the box moves on with the velocity there.
        """
        c = len(self.names)
        if self.times is None:
            return np.tile(self.wind * (t - self.t0), (c, 1)), np.tile(self.wind, (c, 1))
        off, vel = np.zeros((c, 3)), np.zeros((c, 3))
        for i, (tt, o, v) in enumerate(zip(self.times, self.offsets, self.velocities, strict=True)):
            for j in range(3):
                off[i, j] = np.interp(t, tt, o[:, j])
                vel[i, j] = np.interp(t, tt, v[:, j])
            if t < tt[0]:
                off[i] += v[0] * (t - tt[0])
            elif t > tt[-1]:
                off[i] += v[-1] * (t - tt[-1])
        return off, vel


def _motion_rows(path: Path, names: Sequence[str]) -> dict[str, list[list[float]]]:
    """truth_motion.csv's rows per cloud: [t, north, east, down, vn, ve, vd] each."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            missing = [c for c in TRUTH_MOTION_COLUMNS if c not in header]
            if missing:
                raise DataError(
                    f"missing column {missing[0]!r} (needs {','.join(TRUTH_MOTION_COLUMNS)})", path
                )
            idx = [header.index(c) for c in TRUTH_MOTION_COLUMNS]
            rows: dict[str, list[list[float]]] = {n: [] for n in names}
            for lineno, cells in enumerate(reader, start=2):
                if not any(c.strip() for c in cells):
                    continue
                if len(cells) < len(header):
                    raise DataError(
                        f"line {lineno}: {len(cells)} cells, the header has {len(header)}", path
                    )
                name = cells[idx[1]].strip()
                if name not in rows:
                    raise DataError(
                        f"line {lineno}: unknown cloud {name!r:.40} (truth.yaml "
                        f"has {', '.join(names) or 'none'})",
                        path,
                    )
                rows[name].append(
                    [
                        _number(cells[k], col, lineno, path)
                        for k, col in zip(idx, TRUTH_MOTION_COLUMNS, strict=True)
                        if col != "cloud"
                    ]
                )
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from None
    except UnicodeDecodeError:
        raise DataError("not a UTF-8 text file", path) from None
    return rows


def _number(text: str, column: str, lineno: int, path: Path) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise DataError(f"line {lineno}: {column} is not a number: {text.strip()[:20]!r}", path)
    return v


def read_truth_motion(path: str | Path, names: Sequence[str]) -> TruthMotion:
    """Read a truth_motion.csv for the truth clouds ``names``.

    Raises:
        DataError: naming the file: unreadable, a column missing, a cell not a number, a cloud
            not in truth.yaml or without rows, or a cloud's times not strictly increasing.
    """
    p = Path(path)
    rows = _motion_rows(p, names)
    times, offsets, velocities = [], [], []
    for name in names:
        a = np.asarray(rows[name], dtype=float).reshape(-1, 7)
        if len(a) == 0:
            raise DataError(f"cloud {name!r} of truth.yaml has no rows", p)
        bad = np.flatnonzero(np.diff(a[:, 0]) <= 0)
        if len(bad):
            raise DataError(
                f"cloud {name!r}: t does not increase ({a[bad[0], 0]:g} then {a[bad[0] + 1, 0]:g})",
                p,
            )
        times.append(a[:, 0])
        offsets.append(a[:, 1:4])
        velocities.append(a[:, 4:7])
    return TruthMotion(tuple(names), tuple(times), tuple(offsets), tuple(velocities))


def clip_truth_motion(clip: Clip) -> TruthMotion:
    """The motion of a clip's truth boxes: its ``truth_motion`` file where clip.yaml names
    one, else every box drifting with ``wind_ned`` from ``sim.truth_time_s``.

    Raises:
        DataError: a bad truth_motion file or a non-numeric ``wind_ned`` (naming the file).
    """
    names = tuple(c.name for c in clip.truth or ())
    name = clip.info.extra.get("truth_motion")
    if name is not None and names:
        return read_truth_motion(clip.root / str(name), names)
    wind, t0 = truth_drift(clip.info.extra, clip.root / "clip.yaml")
    return TruthMotion(names, wind=wind, t0=t0, stated="wind_ned" in clip.info.extra)
