"""A weaving flight path: the heading swings about the scenario's in coordinated turns.

Why: in straight flight at constant speed a monocular camera cannot tell a cloud surface that
slides under a feature from a range error, nor the along-track wind from a depth scale
(``inference.wind_estimate``'s notes); a turn changes the direction in which the baseline
grows across each ray, which is what separates them (in bearings-only tracking, the observer's
manoeuvre). The weave lets ``skysense sim clip`` measure how much that buys.

The heading offset is ``ψ(t) = A sin(ω t)`` with ``ω = 2π / P``; the aircraft flies at constant
ground speed ``v`` along it, so its along- and cross-track distances are the integrals of
``v cos ψ`` and ``v sin ψ``. The Jacobi–Anger expansion gives both as Bessel series,
``cos(A sin θ) = J0(A) + 2 Σ J2k(A) cos 2kθ`` and ``sin(A sin θ) = 2 Σ J2k+1(A) sin (2k+1)θ``,
integrated term by term here with ``scipy.special.jv`` (for A ≤ 45° the terms beyond
the 16th are below 1e-15). The bank is that of a coordinated turn, ``tan φ = v ψ̇ / g``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: standard gravity, m/s²
G_MS2 = 9.80665
#: Bessel orders kept in the series (J_n(π/4) < 1e-15 beyond)
_ORDERS = 16


@dataclass(frozen=True)
class Weave:
    """A sinusoidal swing of the heading (off when ``amplitude_deg`` is 0).

    Attributes:
        amplitude_deg: the largest heading offset from the scenario's heading, degrees.
        period_s: one full swing (left, right and back), seconds.
        steady_camera: the gimbal pans against the swing (pan = −ψ), so the camera keeps
            looking along the scenario's heading while the aircraft weaves, as a gimbaled
            camera held on the clouds would. Off: the camera is fixed to the body and swings
            with it (off the clouds, at ±30°).
    """

    amplitude_deg: float = 0.0
    period_s: float = 60.0
    steady_camera: bool = False

    @property
    def on(self) -> bool:
        return self.amplitude_deg != 0


def heading_offset_deg(t: np.ndarray | float, weave: Weave) -> np.ndarray:
    """The heading's offset ψ (deg) from the scenario's heading at time(s) t."""
    return weave.amplitude_deg * np.sin(2.0 * np.pi * np.asarray(t, float) / weave.period_s)


def bank_deg(t: np.ndarray | float, speed_ms: float, weave: Weave) -> np.ndarray:
    """The bank angle φ (deg, right wing down positive) of a coordinated turn at time(s) t."""
    w = 2.0 * np.pi / weave.period_s
    rate = np.radians(weave.amplitude_deg) * w * np.cos(w * np.asarray(t, float))  # rad/s
    return np.degrees(np.arctan(speed_ms * rate / G_MS2))


def along_cross_m(t: np.ndarray | float, speed_ms: float, weave: Weave) -> np.ndarray:
    """Along- and cross-track distance (..., 2) in metres flown by time(s) t from t = 0
    (negative t: before it)."""
    from scipy.special import jv  # scipy comes with scikit-learn

    t = np.asarray(t, float)[..., None]
    w = 2.0 * np.pi / weave.period_s
    a = np.radians(weave.amplitude_deg)
    even = 2.0 * np.arange(1, _ORDERS // 2 + 1)  # 2, 4, ...
    odd = even - 1.0  # 1, 3, ...
    along = jv(0, a) * t[..., 0] + np.sum(2 * jv(even, a) * np.sin(even * w * t) / (even * w), -1)
    cross = np.sum(2 * jv(odd, a) * (1 - np.cos(odd * w * t)) / (odd * w), -1)
    return speed_ms * np.stack([along, cross], axis=-1)
