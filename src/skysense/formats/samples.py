"""``RUN/samples.npz``: what each sample frame added, so a run can be replayed beside the flight.

grid.npz holds the final grids and a few snapshots, enough for the report; a replay (the run
bag of ``skysense run --bag-out`` or ``skysense report --bag``) needs every sample frame: its
stamp, the points that entered the grids and both grids after the update. Per-frame arrays of
different lengths are stored concatenated with offsets (``points[off[i]:off[i+1]]``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.formats.run import read_grid_npz, write_npz_atomic

#: per-sample ragged arrays: name -> (columns, dtype)
RAGGED = {
    "points": (3, np.float64),
    "keys3d": (3, np.int64),
    "p3d": (0, np.float64),
    "keys2d": (2, np.int64),
    "p2d": (0, np.float64),
}


@dataclass(frozen=True)
class RunSample:
    """One sample frame of a run.

    Attributes:
        frame, t: the clip's frame number and time (s).
        camera_ned: (3,) camera centre, NED metres.
        points: (N, 3) NED points that entered the grids at this frame.
        keys3d, p3d: (K, 3) cell indices and (K,) probabilities of the 3D grid after it.
        keys2d, p2d: (M, 2) and (M,) of the 2D grid.
    """

    frame: int
    t: float
    camera_ned: np.ndarray
    points: np.ndarray
    keys3d: np.ndarray
    p3d: np.ndarray
    keys2d: np.ndarray
    p2d: np.ndarray


@dataclass(frozen=True)
class RunSamples:
    """A run's samples with what places them: the NED origin (lat, lon, alt), the clip's
    ``time_origin_ns`` (stamp of t = 0), the cell size and the occupancy threshold."""

    samples: list[RunSample]
    origin: tuple[float, float, float]
    time_origin_ns: int
    cell_m: float
    occupied: float

    def stamp_ns(self, s: RunSample) -> int:
        """The recording's stamp of a sample frame, ns."""
        return self.time_origin_ns + round(s.t * 1e9)


def samples_arrays(
    records: Sequence[Mapping[str, np.ndarray]],
    origin: Sequence[float],
    time_origin_ns: int,
    cell_m: float,
    occupied: float,
) -> dict[str, np.ndarray]:
    """The arrays of samples.npz for per-sample records (RunSample's fields as keys)."""
    out: dict[str, np.ndarray] = {
        "frame": np.array([int(r["frame"]) for r in records], np.int64),
        "t": np.array([float(r["t"]) for r in records], np.float64),
        "camera_ned": np.array([r["camera_ned"] for r in records], float).reshape(-1, 3),
        "origin": np.asarray(origin, float).reshape(3),
        "time_origin_ns": np.array(int(time_origin_ns), np.int64),
        "cell_m": np.array(float(cell_m)),
        "occupied": np.array(float(occupied)),
    }
    for name, (cols, dtype) in RAGGED.items():
        parts = [np.asarray(r[name], dtype).reshape((-1, cols) if cols else (-1,)) for r in records]
        empty = np.zeros((0, cols) if cols else (0,), dtype)
        out[name] = np.concatenate(parts) if parts else empty
        out[f"{name}_offsets"] = np.cumsum([0] + [len(p) for p in parts]).astype(np.int64)
    return out


def write_samples_npz(
    path: str | Path, records: Sequence[Mapping[str, np.ndarray]], **header: object
) -> None:
    """Write samples.npz (aside, then into place); ``header`` as ``samples_arrays`` takes it."""
    write_npz_atomic(path, samples_arrays(records, **header))


def read_samples_npz(path: str | Path) -> RunSamples:
    """Read samples.npz back.

    Raises:
        DataError: missing (a run from before samples.npz: rerun it), or not a samples file.
    """
    p = Path(path)
    if not p.is_file():
        raise DataError("missing: the run predates per-sample records; rerun skysense run", p)
    z = read_grid_npz(p)
    try:
        n = len(z["frame"])
        ragged = {
            name: [z[name][z[f"{name}_offsets"][i] : z[f"{name}_offsets"][i + 1]] for i in range(n)]
            for name in RAGGED
        }
        samples = [
            RunSample(
                int(z["frame"][i]),
                float(z["t"][i]),
                z["camera_ned"][i],
                *(ragged[name][i] for name in RAGGED),
            )
            for i in range(n)
        ]
        return RunSamples(
            samples,
            tuple(float(v) for v in z["origin"]),
            int(z["time_origin_ns"]),
            float(z["cell_m"]),
            float(z["occupied"]),
        )
    except (KeyError, IndexError, ValueError) as exc:
        raise DataError(f"not a samples file ({exc})", p) from exc
