"""Navigation samples at their own stamps, brought to the image stamps.

Positions and gimbal angles interpolate linearly (angles unwrapped first, so 179° → -179° is
a 2° step); attitudes by slerp, through ``scipy.spatial.transform.Rotation`` (scipy comes with
scikit-learn, a runtime dependency). Before interpolating, ``coverage`` says which frames lie
inside a series and which fall into a gap longer than ``max_gap``: those are problems, named
by topic, and a frame is never given a pose guessed across a gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

NS = 1_000_000_000


@dataclass
class Series:
    """Samples of one navigation quantity from one topic.

    Attributes:
        topic: where they came from (for messages).
        stamps: (N,) int64 ns, strictly increasing (``sorted_series`` makes them so).
        values: (N, K) float: K linear quantities, or (N, 4) quaternions x, y, z, w.
    """

    topic: str
    stamps: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return len(self.stamps)


def sorted_series(
    topic: str, stamps: list[int], values: list
) -> tuple[Series, list[tuple[int, int, int]]]:
    """A Series from samples in arrival order, and those whose stamp went backwards.

    A sample with the same stamp as the previous one replaces it (a driver that publishes
    twice); one earlier than the latest so far is left out and reported as
    (its index, its stamp, the latest stamp before it), not silently reordered.
    """
    keep_t: list[int] = []
    keep_v: list = []
    backwards: list[tuple[int, int, int]] = []
    for i, (t, v) in enumerate(zip(stamps, values, strict=True)):
        if keep_t and t < keep_t[-1]:
            backwards.append((i, int(t), keep_t[-1]))
        elif keep_t and t == keep_t[-1]:
            keep_v[-1] = v
        else:
            keep_t.append(int(t))
            keep_v.append(v)
    vals = np.asarray(keep_v, float).reshape(len(keep_t), -1)
    return Series(topic, np.asarray(keep_t, np.int64), vals), backwards


@dataclass
class Gap:
    """Frames that fall between two samples further apart than allowed.

    Attributes:
        start_ns, end_ns: the stamps of the samples around the gap.
        frames: (M,) indices of the frames inside it.
    """

    start_ns: int
    end_ns: int
    frames: np.ndarray


def coverage(
    series: Series, t_ns: np.ndarray, max_gap_ns: int
) -> tuple[np.ndarray, np.ndarray, list[Gap]]:
    """Where frames at stamps ``t_ns`` (F,) stand against ``series``.

    Returns:
        before (F,) bool: the frame precedes the first sample; after (F,) bool: it follows
        the last; and the gaps (bracketing samples more than ``max_gap_ns`` apart) that hold
        at least one frame.
    """
    s = series.stamps
    t = np.asarray(t_ns, np.int64)
    if len(s) == 0:
        return np.ones(len(t), bool), np.zeros(len(t), bool), []
    before, after = t < s[0], t > s[-1]
    inside = ~before & ~after
    j = np.clip(np.searchsorted(s, t, side="right") - 1, 0, max(len(s) - 2, 0))
    gaps: list[Gap] = []
    if len(s) > 1:
        exact = np.isin(t, s)
        wide = inside & ~exact & (s[np.minimum(j + 1, len(s) - 1)] - s[j] > max_gap_ns)
        for k in np.unique(j[wide]):
            gaps.append(Gap(int(s[k]), int(s[k + 1]), np.flatnonzero(wide & (j == k))))
    return before, after, gaps


def _bracket(stamps: np.ndarray, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left sample index (F,) and weight (F,) in [0, 1] of each stamp."""
    j = np.clip(np.searchsorted(stamps, t_ns, side="right") - 1, 0, max(len(stamps) - 2, 0))
    if len(stamps) == 1:
        return j, np.zeros(len(t_ns))
    # differences in int64 ns first: float64 seconds since 1970 would lose the nanoseconds
    span = (stamps[j + 1] - stamps[j]).astype(float)
    w = (np.asarray(t_ns, np.int64) - stamps[j]).astype(float) / span
    return j, np.clip(w, 0.0, 1.0)


def _exact(stamps: np.ndarray, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which stamps (F,) equal a sample's, and that sample's index (F,)."""
    k = np.minimum(np.searchsorted(stamps, t_ns), len(stamps) - 1)
    return stamps[k] == np.asarray(t_ns, np.int64), k


def interp_linear(series: Series, t_ns: np.ndarray, period: float | None = None) -> np.ndarray:
    """Values (F, K) at stamps ``t_ns`` (F,), linear between samples, the sample's own at one.

    Args:
        period: for angles, their period (360 for degrees, 2π for radians): the samples are
            unwrapped before interpolating and the result wrapped to [-period/2, period/2).
    """
    raw = series.values
    v = raw if period is None else np.unwrap(raw, axis=0, period=period)
    j, w = _bracket(series.stamps, t_ns)
    out = v[j] if len(series) == 1 else v[j] + (v[j + 1] - v[j]) * w[:, None]
    if period is not None:
        out = (out + period / 2) % period - period / 2
    hit, k = _exact(series.stamps, t_ns)
    out[hit] = raw[k[hit]]  # a frame stamped like a sample gets that sample, to the last bit
    return out


def interp_slerp(series: Series, t_ns: np.ndarray) -> np.ndarray:
    """Rotations (F, 3, 3) at stamps ``t_ns`` (F,) from quaternions (N, 4), by slerp.

    ``R = R_j · exp(w · log(R_jᵀ R_j+1))``: the shortest rotation between the two samples at
    constant rate.
    """
    rots = Rotation.from_quat(series.values)
    j, w = _bracket(series.stamps, t_ns)
    if len(series) == 1:
        out = rots[j].as_matrix()
    else:
        rel = (rots[j].inv() * rots[j + 1]).as_rotvec()
        out = (rots[j] * Rotation.from_rotvec(rel * w[:, None])).as_matrix()
    hit, k = _exact(series.stamps, t_ns)
    out[hit] = rots[k[hit]].as_matrix() if hit.any() else out[hit]
    return out
