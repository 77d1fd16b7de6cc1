"""A weaving flight path: the heading swings about the scenario's in coordinated turns.

Why: in straight flight at constant speed a monocular camera cannot tell a cloud surface that
slides under a feature from a range error, nor the along-track wind from a depth scale
(``inference.wind_estimate``'s notes); a turn changes the direction in which the baseline
grows across each ray, which is what separates them (in bearings-only tracking, the observer's
manoeuvre). The weave lets ``skysense sim clip`` measure how much that buys.

The heading offset is ``ψ(t) = A sin(2π t / P)``; the aircraft flies at constant ground speed
``v`` along it, so its along- and cross-track distances are the integrals of ``v cos ψ`` and
``v sin ψ``. Those have no closed form (Bessel series), so they are integrated numerically on
a fine grid here: no library offers a weave. The bank is that of a coordinated turn,
``tan φ = v ψ̇ / g``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: standard gravity, m/s²
G_MS2 = 9.80665
#: integration step, s (the path's error is below a millimetre over 10 minutes)
_STEP_S = 0.02


@dataclass(frozen=True)
class Weave:
    """A sinusoidal swing of the heading (off when ``amplitude_deg`` is 0).

    Attributes:
        amplitude_deg: the largest heading offset from the scenario's heading, degrees.
        period_s: one full swing (left, right and back), seconds.
    """

    amplitude_deg: float = 0.0
    period_s: float = 60.0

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
    """Along- and cross-track distance (..., 2) in metres flown by time(s) t from t = 0.

    ``ψ`` is odd in t, so the along-track distance is odd and the cross-track one even; the
    grid covers ``[0, max |t|]`` and negative times (a stamp offset) follow by symmetry.
    """
    t = np.asarray(t, float)
    a = np.abs(t)
    top = float(a.max()) if a.size else 0.0
    grid = np.arange(0.0, top + 2 * _STEP_S, _STEP_S)
    psi = np.radians(heading_offset_deg(grid, weave))
    step = np.diff(grid)
    along = np.concatenate([[0.0], np.cumsum(0.5 * step * (np.cos(psi[1:]) + np.cos(psi[:-1])))])
    cross = np.concatenate([[0.0], np.cumsum(0.5 * step * (np.sin(psi[1:]) + np.sin(psi[:-1])))])
    out = np.stack([np.sign(t) * np.interp(a, grid, along), np.interp(a, grid, cross)], axis=-1)
    return speed_ms * out
