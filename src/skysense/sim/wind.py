"""How a scenario's clouds drift: wind shear by height and a common gust process.

With a constant wind every cloud drifts by ``wind_ned * t`` (``World.wind_ned``, the old and
default path). With shear or gusts each cloud (truth object) drifts rigidly with its own
velocity ``wind + h · shear`` (h: its box centre's height above the aircraft's start
altitude, km, at t = 0) plus a gust shared by all clouds: a first-order Gauss–Markov process
in north and east, sampled here once and held between samples, so its integral (the extra
displacement) is exact at any time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Gusts:
    """A first-order Gauss–Markov gust in north and east, shared by all clouds.

    Attributes:
        sigma_ms: stationary 1-sigma per axis, m/s (0: no gusts).
        tau_s: correlation time, s: the autocorrelation at lag L is ``exp(-L / tau_s)``.
    """

    sigma_ms: float = 0.0
    tau_s: float = 30.0


def gust_series(
    rng: np.random.Generator, t_end: float, step_s: float, sigma_ms: float, tau_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Sample the gust process on ``0, step_s, 2·step_s, ...`` up to at least ``t_end``.

    The exact discretisation of the Ornstein–Uhlenbeck process: ``g_0 ~ N(0, σ²)`` (started
    stationary), ``g_{k+1} = φ g_k + σ √(1 − φ²) w_k`` with ``φ = exp(−step/τ)``.

    Args:
        rng: the generator.
        t_end: the last time needed, s.
        step_s: the sample spacing, s (> 0).
        sigma_ms: stationary 1-sigma, m/s.
        tau_s: correlation time, s (> 0).

    Returns:
        ``(t, v)``: (K,) sample times, s, and (K, 2) north and east gust velocity, m/s.
    """
    k = int(np.ceil(max(t_end, 0.0) / step_s)) + 2
    phi = float(np.exp(-step_s / tau_s))
    w = rng.standard_normal((k, 2))
    v = np.empty((k, 2))
    v[0] = sigma_ms * w[0]
    q = sigma_ms * np.sqrt(1.0 - phi * phi)
    for i in range(1, k):
        v[i] = phi * v[i - 1] + q * w[i]
    return np.arange(k) * step_s, v


@dataclass(frozen=True)
class CloudMotion:
    """Per-object rigid drift: a constant velocity each plus a common, held gust.

    Attributes:
        velocity: (O, 3) each object's drift without gusts (wind + shear at its height), NED m/s.
        gust_t: (K,) gust sample times, s, evenly spaced from 0 (empty: no gusts).
        gust_v: (K, 2) north and east gust velocity, m/s, held from each sample to the next.
    """

    velocity: np.ndarray
    gust_t: np.ndarray
    gust_v: np.ndarray

    def _gust(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The gust's (3,) displacement since t = 0 and its (3,) velocity at t."""
        if len(self.gust_t) == 0:
            return np.zeros(3), np.zeros(3)
        step = float(self.gust_t[1] - self.gust_t[0]) if len(self.gust_t) > 1 else 1.0
        k = int(np.clip(np.floor(t / step + 1e-9), 0, len(self.gust_t) - 1))
        before = np.sum(self.gust_v[:k], axis=0) * step
        vel = self.gust_v[k]
        disp = before + vel * (t - self.gust_t[k])
        return np.array([disp[0], disp[1], 0.0]), np.array([vel[0], vel[1], 0.0])

    def offsets(self, t: float) -> np.ndarray:
        """(O, 3) each object's displacement from its t = 0 position, NED m."""
        disp, _ = self._gust(t)
        return self.velocity * t + disp[None, :]

    def velocities(self, t: float) -> np.ndarray:
        """(O, 3) each object's drift velocity at t, NED m/s."""
        _, vel = self._gust(t)
        return self.velocity + vel[None, :]


def shear_velocities(
    centers_ned: np.ndarray, wind_ned_ms: np.ndarray, shear_ms_per_km: np.ndarray
) -> np.ndarray:
    """(O, 3) drift velocities of boxes centred at ``centers_ned`` (O, 3), NED m.

    The height above the NED origin (the aircraft's start altitude) is ``-down / 1000`` km;
    each box drifts with ``wind_ned_ms + height · shear_ms_per_km``.
    """
    h_km = -np.asarray(centers_ned, dtype=float).reshape(-1, 3)[:, 2] / 1000.0
    return (
        np.asarray(wind_ned_ms, float)[None, :]
        + h_km[:, None] * np.asarray(shear_ms_per_km, float)[None, :]
    )


__all__ = ["CloudMotion", "Gusts", "gust_series", "shear_velocities"]
