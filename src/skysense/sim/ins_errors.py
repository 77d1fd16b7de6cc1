"""INS errors of a rendered clip's metadata: a held bias, a random walk and white noise.

A real INS reports its pose with errors of three kinds (what a navigation datasheet states):
a bias that stays for the whole flight segment, a random walk (integrated sensor noise, its
spread growing with the square root of time) and white noise per sample. The renderer draws
them here, per axis, from an explicit generator; the images keep the true pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the random walk's share of the stated accuracy is its spread after this long, s
ACCURACY_HORIZON_S = 10.0


@dataclass(frozen=True)
class InsErrors:
    """1-sigma magnitudes of the metadata's pose errors, per axis (all 0: error-free).

    Attributes:
        attitude_bias_deg: roll, pitch and yaw bias, drawn once per clip, deg.
        attitude_random_walk_deg_per_sqrt_s: attitude random walk, deg/√s.
        attitude_white_deg: attitude white noise per frame, deg.
        position_bias_m: north, east and down bias, drawn once per clip, m.
        position_random_walk_m_per_sqrt_s: position random walk, m/√s.
        position_white_m: position white noise per frame, m.
    """

    attitude_bias_deg: float = 0.0
    attitude_random_walk_deg_per_sqrt_s: float = 0.0
    attitude_white_deg: float = 0.0
    position_bias_m: float = 0.0
    position_random_walk_m_per_sqrt_s: float = 0.0
    position_white_m: float = 0.0

    @property
    def any(self) -> bool:
        """Whether any magnitude is non-zero."""
        return any(v != 0 for v in self.values())

    def values(self) -> tuple[float, ...]:
        """The six magnitudes in field order."""
        return (
            self.attitude_bias_deg,
            self.attitude_random_walk_deg_per_sqrt_s,
            self.attitude_white_deg,
            self.position_bias_m,
            self.position_random_walk_m_per_sqrt_s,
            self.position_white_m,
        )

    def stated_accuracy(self, horizon_s: float = ACCURACY_HORIZON_S) -> tuple[float, float]:
        """(position m, attitude deg): root-sum-square of bias, white noise and the random
        walk's spread after ``horizon_s`` (what clip.yaml's ``nav_accuracy`` states)."""
        pos = np.sqrt(
            self.position_bias_m**2
            + self.position_white_m**2
            + self.position_random_walk_m_per_sqrt_s**2 * horizon_s
        )
        att = np.sqrt(
            self.attitude_bias_deg**2
            + self.attitude_white_deg**2
            + self.attitude_random_walk_deg_per_sqrt_s**2 * horizon_s
        )
        return float(pos), float(att)


def error_components(
    times: np.ndarray, bias: float, random_walk: float, white: float, rng: np.random.Generator
) -> np.ndarray:
    """One quantity's error on three axes: bias + random walk + white noise.

    Args:
        times: (F,) frame times, s, non-decreasing.
        bias: 1-sigma of the bias (one draw per axis, held for all frames).
        random_walk: random-walk density per √s: the walk starts at 0 at ``times[0]`` and adds
            N(0, random_walk·√dt) per frame, so its variance at t is random_walk²·(t − times[0]).
        white: 1-sigma of the per-frame white noise.
        rng: the generator; 3 + 3F + 3F standard normals are drawn, whatever the magnitudes.

    Returns:
        (F, 3) errors in the unit of the magnitudes.
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    n = len(t)
    b = rng.standard_normal(3) * bias
    step_sigma = random_walk * np.sqrt(np.diff(t, prepend=t[:1]))  # the first step is 0
    steps = rng.standard_normal((n, 3)) * step_sigma[:, None]
    w = rng.standard_normal((n, 3)) * white
    return b[None, :] + np.cumsum(steps, axis=0) + w


def ins_error_series(
    times: np.ndarray, errors: InsErrors, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The metadata's position and attitude errors at every frame.

    Args:
        times: (F,) frame times, s.
        errors: the magnitudes.
        rng: the generator (position drawn first, then attitude).

    Returns:
        ``(position, attitude)``: (F, 3) NED position errors, m, and (F, 3) roll, pitch, yaw
        errors, deg.
    """
    pos = error_components(
        times,
        errors.position_bias_m,
        errors.position_random_walk_m_per_sqrt_s,
        errors.position_white_m,
        rng,
    )
    att = error_components(
        times,
        errors.attitude_bias_deg,
        errors.attitude_random_walk_deg_per_sqrt_s,
        errors.attitude_white_deg,
        rng,
    )
    return pos, att


__all__ = ["ACCURACY_HORIZON_S", "InsErrors", "error_components", "ins_error_series"]
