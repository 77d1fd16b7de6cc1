"""World-fixed procedural texture: sums of plane waves with footprint-aware anti-aliasing.

Why plane waves and not lattice (Perlin/value) noise: a lattice noise costs eight gathers per
octave and pixel in numpy; a sum of K random plane waves costs one small matrix product and K
sines, and each wave has one known wavelength, so a wave that would alias (shorter than a few
pixels' footprint at that distance) is faded out analytically. That gives texture that is fixed
in world coordinates (a feature is a real 3D point), has contrast at several scales and is
band-limited in every frame, which is what Lucas–Kanade tracking on rendered clips needs.
Written by hand: no maintained library evaluates band-limited 3D noise at arbitrary points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CHUNK = 1 << 16


@dataclass(frozen=True)
class WaveNoise:
    """A fixed sum of plane waves ``sum_k a_k sin(k_k · x + phi_k + rate_k t)``.

    Attributes:
        wavevectors: (K, D) wave vectors in rad/m (D = 3 for volumes, 2 for ground planes).
        phases: (K,) phases in rad.
        amplitudes: (K,) amplitudes (the sum is normalised to unit variance).
        wavelengths: (K,) wavelengths in metres (``2π / |k|``).
        rates: (K,) phase drift in rad/s (cloud evolution; zero for a static texture).
    """

    wavevectors: np.ndarray
    phases: np.ndarray
    amplitudes: np.ndarray
    wavelengths: np.ndarray
    rates: np.ndarray

    @classmethod
    def sample(
        cls,
        rng: np.random.Generator,
        wavelength_range: tuple[float, float],
        n_waves: int = 24,
        dims: int = 3,
        roughness: float = 0.75,
        stretch: tuple[float, ...] | None = None,
        drift_rate: float = 0.0,
    ) -> WaveNoise:
        """Draw a texture: log-uniform wavelengths, random directions and phases.

        Args:
            rng: the generator all randomness comes from.
            wavelength_range: shortest and longest wavelength, metres.
            n_waves: number of plane waves.
            dims: 3 (volumes) or 2 (ground, layers).
            roughness: amplitude ~ wavelength**roughness (larger: smoother).
            stretch: per-axis scale of the wave vectors (e.g. (1, 6) gives streaks along x).
            drift_rate: phase drift scale in rad/s (0: static texture).
        """
        lo, hi = wavelength_range
        wl = np.exp(np.linspace(np.log(hi), np.log(lo), n_waves)) * rng.uniform(0.85, 1.15, n_waves)
        dirs = rng.normal(size=(n_waves, dims))
        if stretch is not None:
            dirs = dirs * np.asarray(stretch, dtype=float)
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        k = dirs * (2.0 * np.pi / wl)[:, None]
        amp = wl**roughness
        amp = amp / np.sqrt(np.sum(amp**2) / 2.0)
        phases = rng.uniform(0.0, 2.0 * np.pi, n_waves)
        rates = drift_rate * rng.uniform(-1.0, 1.0, n_waves)
        return cls(k, phases, amp, wl, rates)

    @classmethod
    def stack(cls, noises: list[WaveNoise]) -> WaveNoise:
        """Several noises evaluated in one pass; calling the result returns (N, len(noises))."""
        k = sum(len(n.phases) for n in noises)
        amp = np.zeros((k, len(noises)))
        s = 0
        for j, n in enumerate(noises):
            amp[s : s + len(n.phases), j] = n.amplitudes
            s += len(n.phases)
        cat = [np.concatenate([getattr(n, f) for n in noises]) for f in ("wavevectors", "phases")]
        return cls(
            cat[0],
            cat[1],
            amp,
            np.concatenate([n.wavelengths for n in noises]),
            np.concatenate([n.rates for n in noises]),
        )

    def __call__(
        self,
        points: np.ndarray,
        footprint_m: np.ndarray | float | None = None,
        t: float = 0.0,
        origin: np.ndarray | None = None,
    ) -> np.ndarray:
        """Evaluate at points; roughly zero-mean, unit variance where nothing is faded.

        Args:
            points: (N, D) world points in metres (float64), or offsets from ``origin``.
            footprint_m: (N,) or scalar size of one pixel at each point, metres; waves shorter
                than 2 footprints are removed, those longer than 4 kept, a linear ramp between.
            t: time in seconds (for evolving textures).
            origin: an offset added to ``points`` in float64 before the float32 evaluation.

        Returns:
            (N,) float32, or (N, M) for a stacked noise of M outputs.
        """
        pts = np.asarray(points)
        n = len(pts)
        amp = self.amplitudes.reshape(len(self.phases), -1).astype(np.float32)
        out = np.empty((n, amp.shape[1]), np.float32)
        base = self.phases + self.rates * t
        if origin is not None:
            base = base + self.wavevectors @ np.asarray(origin, dtype=float)
        base = np.mod(base, 2.0 * np.pi).astype(np.float32)
        k32 = self.wavevectors.T.astype(np.float32)
        wl = self.wavelengths.astype(np.float32)
        fp = (
            None
            if footprint_m is None
            else np.broadcast_to(np.asarray(footprint_m, np.float32), (n,))
        )
        for s in range(0, n, _CHUNK):
            p = pts[s : s + _CHUNK].astype(np.float32)
            if fp is None:
                on, ramp = np.ones(len(wl), bool), np.zeros(len(wl), bool)
            else:
                f = fp[s : s + _CHUNK]
                on = wl >= 4.0 * f.max()  # kept everywhere in this chunk
                ramp = ~on & (wl > 2.0 * f.min())  # faded somewhere in this chunk
            acc = np.zeros((len(p), amp.shape[1]), np.float32)
            if on.any():
                ph = p @ k32[:, on]
                ph += base[on]
                np.sin(ph, out=ph)
                acc += ph @ amp[on]
            if ramp.any():
                ph = p @ k32[:, ramp]
                ph += base[ramp]
                np.sin(ph, out=ph)
                w = wl[ramp][None, :] / np.maximum(fp[s : s + _CHUNK, None], 1e-6)
                w -= 2.0
                w *= 0.5
                np.clip(w, 0.0, 1.0, out=w)
                ph *= w
                acc += ph @ amp[ramp]
            out[s : s + _CHUNK] = acc
        return out[:, 0] if self.amplitudes.ndim == 1 else out
