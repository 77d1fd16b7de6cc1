"""The procedural world: clouds, cirrus, terrain, sky and light, all fixed when it is built.

A World holds only parameters (arrays and numbers). All randomness is drawn when it is
built (``sample_world`` or ``scenario_world``); rendering it is a pure function of the world,
the camera, the pose and the time, so any frame can be re-rendered exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skysense.sim.clouds import Blobs
from skysense.sim.noise import WaveNoise
from skysense.sim.wind import CloudMotion


def smoothstep(e0: float, e1: float, x: np.ndarray | float) -> np.ndarray:
    """Hermite step from 0 at ``e0`` to 1 at ``e1``."""
    t = np.clip((np.asarray(x, dtype=np.float32) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True)
class CloudObject:
    """One labelled cloud (an instance in masks and polygons).

    Attributes:
        name: shown in truth.yaml.
        kind: ``cumulus``, ``stratocumulus``, ``cirrus``, ``towering`` or ``cumulonimbus``.
        box_lo, box_hi: the ground-truth box at t = 0 (NED metres); every blob of the object
            lies inside it (cirrus: the layer's slab around the view).
    """

    name: str
    kind: str
    box_lo: tuple[float, float, float]
    box_hi: tuple[float, float, float]


@dataclass(frozen=True)
class CirrusLayer:
    """A thin, semi-transparent fibrous layer on the plane ``down = layer_d``.

    Opacity is ``alpha_max * smoothstep(threshold, threshold + 1, noise)``; with ``alpha_max``
    above 0.5 its densest streaks count as cloud in the mask (see ``render.CLOUD_ALPHA``).
    """

    layer_d: float
    alpha_max: float
    threshold: float
    noise: WaveNoise
    obj: int


@dataclass(frozen=True)
class Lighting:
    """Sun and sky for one time of day (linear RGB)."""

    sun_dir: np.ndarray  #: unit vector towards the sun, NED
    sun_rgb: np.ndarray
    zenith_rgb: np.ndarray
    horizon_rgb: np.ndarray
    ambient_rgb: np.ndarray
    sun_elevation_deg: float


@dataclass(frozen=True)
class Terrain:
    """A flat ground plane at ``down = ground_d`` with land-use textures in world coordinates.

    Land use comes from three low-frequency 2D noises (water, town, forest) compared with
    thresholds; fields are parcels of ``parcel_m`` with hashed crops; snow covers what lies
    above the snow noise threshold.
    """

    ground_d: float
    landuse: WaveNoise  #: stacked 2D noises: water, town, forest, snow, fine detail
    parcel_m: float
    water: float
    town: float
    forest: float
    snow: float
    seed: int
    kind: str = "farmland"  #: the ground's shader (``grounds.GROUND_SHADERS``); noises per kind


@dataclass(frozen=True)
class World:
    """Everything a frame is rendered from.

    Attributes:
        blobs: the ellipsoids of all cumulus and stratocumulus objects.
        objects: the labelled clouds; ``blobs.obj`` and ``CirrusLayer.obj`` index into it.
        cirrus: zero or more cirrus layers.
        lighting: sun and sky.
        terrain: the ground.
        visibility_m: meteorological visibility (Koschmieder: contrast 2 % at this distance).
        texture: world-fixed 3D texture of cloud surfaces.
        wind_ned: cloud drift, m/s (blobs and texture move with it; truth boxes are at t = 0).
        motion: None for that one common drift; else each object's own rigid drift (wind
            shear and gusts, ``sim.wind``), which replaces ``wind_ned * t`` for the clouds.
        evolution: 0 for static clouds; >0 lets blobs shrink and swell (never beyond their
            t = 0 size, so they stay inside their boxes) and the texture evolve.
        look: the cloud appearance model that shades the blobs (``looks.LOOKS``).
    """

    blobs: Blobs
    objects: tuple[CloudObject, ...]
    cirrus: tuple[CirrusLayer, ...]
    lighting: Lighting
    terrain: Terrain
    visibility_m: float
    texture: WaveNoise
    wind_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    evolution: float = 0.0
    look: str = "cumulus"
    motion: CloudMotion | None = None

    def drift(self, t: float) -> np.ndarray:
        """(O, 3) each object's displacement from its t = 0 box at time ``t``, NED m."""
        if self.motion is None:
            w = np.asarray(self.wind_ned, dtype=float) * t
            return np.tile(w, (len(self.objects), 1))
        return self.motion.offsets(t)

    def drift_velocity(self, t: float) -> np.ndarray:
        """(O, 3) each object's drift velocity at time ``t``, NED m/s."""
        if self.motion is None:
            return np.tile(np.asarray(self.wind_ned, dtype=float), (len(self.objects), 1))
        return self.motion.velocities(t)

    def blob_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Blob centres and semi-axes at time ``t`` (wind drift and evolution applied)."""
        if self.motion is None:
            centers = self.blobs.centers + np.asarray(self.wind_ned, dtype=float) * t
        else:
            centers = self.blobs.centers + self.motion.offsets(t)[self.blobs.obj]
        axes = self.blobs.axes
        if self.evolution > 0 and len(axes):
            # shrink-only breathing with a period of about 2 minutes: stays inside the box
            k = 1.0 - 0.25 * min(self.evolution, 1.0) * (
                0.5 + 0.5 * np.sin(0.05 * t + self.blobs.phase)
            )
            axes = axes * k[:, None]
        return centers, axes


def make_lighting(sun_elevation_deg: float, sun_azimuth_deg: float) -> Lighting:
    """Sun and sky colours from the sun's position; below about -4° it is dusk turning to night."""
    el, az = np.radians(sun_elevation_deg), np.radians(sun_azimuth_deg)
    sun_dir = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
    day = float(smoothstep(-6.0, 15.0, sun_elevation_deg))
    warm = float(1.0 - smoothstep(2.0, 35.0, sun_elevation_deg))
    strength = float(smoothstep(-4.0, 10.0, sun_elevation_deg))
    sun_rgb = (
        strength
        * ((1 - warm) * np.array([1.0, 0.97, 0.9]) + warm * np.array([1.0, 0.55, 0.3]))
        * 1.1
    )
    zenith = (1 - day) * np.array([0.015, 0.025, 0.07]) + day * np.array([0.10, 0.22, 0.55])
    horizon_day = np.array([0.55, 0.65, 0.8])
    horizon_dusk = np.array([0.45, 0.25, 0.18])
    horizon = day * (
        (1 - warm) * horizon_day + warm * (0.5 * horizon_day + 0.5 * horizon_dusk * 1.3)
    )
    horizon = horizon + (1 - day) * horizon_dusk * 0.4
    ambient = 0.55 * zenith + 0.45 * horizon
    return Lighting(sun_dir, sun_rgb, zenith, horizon, ambient, float(sun_elevation_deg))


def make_terrain(
    rng: np.random.Generator,
    ground_d: float,
    water: float = 0.15,
    town: float = 0.1,
    forest: float = 0.3,
    snow: float = 0.0,
) -> Terrain:
    """A ground plane with land-use shares roughly ``water``, ``town``, ``forest``, ``snow``.

    The shares are turned into thresholds on unit-variance noise (normal quantiles).
    """
    from statistics import NormalDist

    def thr(share: float) -> float:
        share = float(np.clip(share, 1e-4, 1 - 1e-4))
        return NormalDist().inv_cdf(1.0 - share)

    return Terrain(
        ground_d=float(ground_d),
        landuse=WaveNoise.stack(
            [
                WaveNoise.sample(rng, (900.0, 12000.0), n_waves=8, dims=2, roughness=0.6)
                for _ in range(4)
            ]
            + [WaveNoise.sample(rng, (6.0, 400.0), n_waves=10, dims=2, roughness=0.5)]
        ),
        parcel_m=float(rng.uniform(150.0, 450.0)),
        water=thr(water),
        town=thr(town),
        forest=thr(forest),
        snow=thr(snow) if snow > 0 else 99.0,
        seed=int(rng.integers(0, 2**31 - 1)),
    )


def cloud_texture(rng: np.random.Generator, drift_rate: float = 0.0) -> WaveNoise:
    """World-fixed cloud texture: wavelengths 12 m to 1.5 km, so features show at 1-20 km."""
    return WaveNoise.sample(
        rng, (12.0, 1500.0), n_waves=28, dims=3, roughness=0.55, drift_rate=drift_rate
    )
