"""Colours of sky, ground, cirrus and cloud surfaces (linear RGB, float32)."""

from __future__ import annotations

import numpy as np

from skysense.sim.world import CirrusLayer, Lighting, Terrain, smoothstep

#: Koschmieder's constant: at the visibility distance the contrast has fallen to 2 %
KOSCHMIEDER = 3.912

_CROPS = np.array(
    [
        [0.10, 0.22, 0.05],
        [0.42, 0.37, 0.13],
        [0.26, 0.17, 0.09],
        [0.20, 0.32, 0.10],
        [0.33, 0.30, 0.12],
        [0.14, 0.27, 0.08],
    ],
    dtype=np.float32,
)
_FOREST = np.array([0.035, 0.085, 0.03], dtype=np.float32)
_TOWN = np.array([0.22, 0.21, 0.20], dtype=np.float32)
_ROOF_BRIGHT = np.array([0.72, 0.68, 0.62], dtype=np.float32)
_ROOF_RED = np.array([0.45, 0.17, 0.12], dtype=np.float32)
_WATER = np.array([0.02, 0.045, 0.07], dtype=np.float32)
_SNOW = np.array([0.86, 0.88, 0.92], dtype=np.float32)


def haze_factor(distance_m: np.ndarray, visibility_m: float) -> np.ndarray:
    """Transmittance of the haze over ``distance_m`` (1 = clear, 0 = all haze)."""
    return np.exp(-KOSCHMIEDER / visibility_m * np.asarray(distance_m, dtype=np.float32)).astype(
        np.float32
    )


def sky_rgb(u: np.ndarray, light: Lighting) -> np.ndarray:
    """Sky colour (N, 3) for unit rays u (N, 3) in NED: gradient to the horizon, sun and glow."""
    up = np.clip(-u[:, 2], 0.0, 1.0).astype(np.float32)
    g = (1.0 - up) ** 4
    col = (
        light.zenith_rgb.astype(np.float32)[None] * (1 - g)[:, None]
        + light.horizon_rgb.astype(np.float32)[None] * g[:, None]
    )
    cosang = np.clip(u @ light.sun_dir, -1.0, 1.0).astype(np.float32)
    glow = 0.35 * np.maximum(cosang, 0.0) ** 12 + 0.25 * np.maximum(cosang, 0.0) ** 200
    disk = smoothstep(np.cos(np.radians(0.45)), np.cos(np.radians(0.25)), cosang) * 12.0
    col += (glow + disk)[:, None] * light.sun_rgb.astype(np.float32)[None]
    return col


def _hash2(i: np.ndarray, j: np.ndarray, seed: int) -> np.ndarray:
    """A deterministic pseudo-random value in [0, 1) per integer cell (classic sine hash)."""
    v = np.sin(i * 127.1 + j * 311.7 + (seed % 10007) * 0.731) * 43758.5453
    return (v - np.floor(v)).astype(np.float32)


def ground_rgb(
    pts: np.ndarray, footprint: np.ndarray, terrain: Terrain, light: Lighting
) -> np.ndarray:
    """Lit ground colour (N, 3) at ground points pts (N, 2) (north, east), metres.

    ``footprint`` (N,) is the pixel size on the ground in metres: patterns finer than a few
    pixels fade to their mean colour instead of aliasing.
    """
    n = len(pts)
    fields = terrain.landuse(pts, footprint)
    water, town, forest, snow, detail = (fields[:, i] for i in range(5))
    # fields: parcels in a grid rotated by 17 degrees, a crop colour per parcel
    ca, sa = np.cos(0.3), np.sin(0.3)
    q = pts @ np.array([[ca, -sa], [sa, ca]])
    cell = terrain.parcel_m
    h = _hash2(np.floor(q[:, 0] / cell), np.floor(q[:, 1] / (cell * 0.6)), terrain.seed)
    crop = _CROPS[np.minimum((h * len(_CROPS)).astype(int), len(_CROPS) - 1)]
    fade = np.clip(cell / (4.0 * footprint) - 0.5, 0.0, 1.0)[:, None]
    col = crop * fade + _CROPS.mean(axis=0)[None] * (1 - fade)
    col = col * (1.0 + 0.12 * detail[:, None])
    fsel = forest > terrain.forest
    col[fsel] = _FOREST[None] * (1.0 + 0.25 * detail[fsel, None])
    tsel = town > terrain.town
    if tsel.any():
        tq = pts[tsel]
        rh = _hash2(np.floor(tq[:, 0] / 22.0), np.floor(tq[:, 1] / 22.0), terrain.seed + 1)
        roof = np.where(
            (rh > 0.75)[:, None],
            _ROOF_BRIGHT[None],
            np.where((rh > 0.55)[:, None], _ROOF_RED[None], _TOWN[None]),
        )
        rf = np.clip(22.0 / (3.0 * footprint[tsel]) - 0.5, 0.0, 1.0)[:, None]
        mean_roof = 0.25 * _ROOF_BRIGHT + 0.2 * _ROOF_RED + 0.55 * _TOWN
        col[tsel] = roof * rf + mean_roof[None] * (1 - rf)
    col[snow > terrain.snow] = _SNOW[None] * (1.0 + 0.04 * detail[snow > terrain.snow, None])
    wsel = water > terrain.water
    col[wsel] = _WATER[None] + 0.25 * light.horizon_rgb.astype(np.float32)[None]
    sun_up = max(float(-light.sun_dir[2]), 0.0)
    lit = light.sun_rgb * (0.15 + 0.85 * sun_up) * 0.9 + light.ambient_rgb * 0.7
    return (col * lit.astype(np.float32)[None]).reshape(n, 3)


def cirrus_alpha(layer: CirrusLayer, pts: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """Cirrus opacity (N,) at layer points pts (N, 2)."""
    v = layer.noise(pts, footprint)
    return (layer.alpha_max * smoothstep(layer.threshold, layer.threshold + 1.2, v)).astype(
        np.float32
    )


def cirrus_rgb(light: Lighting) -> np.ndarray:
    """The colour of cirrus (3,): bright, lit from the side, slightly bluish from the sky."""
    return (0.85 * light.sun_rgb + 0.9 * light.ambient_rgb).astype(np.float32)


def cloud_rgb(
    normals: np.ndarray,
    rel_height: np.ndarray,
    texture: np.ndarray,
    u: np.ndarray,
    light: Lighting,
) -> np.ndarray:
    """Lit cloud surface colour (N, 3).

    Args:
        normals: (N, 3) unit outward normals of the ellipsoid hit (NED).
        rel_height: (N,) 0 at the cloud's base, 1 at its top (bases are darker: self-shadow).
        texture: (N,) world-fixed texture value (about unit variance).
        u: (N, 3) unit viewing rays (for the forward-scattering glow towards the sun).
        light: the sun and sky.
    """
    ndl = normals @ light.sun_dir.astype(np.float32)
    diffuse = np.clip((ndl + 0.4) / 1.4, 0.0, 1.0)
    hh = np.clip(rel_height, 0.0, 1.0)
    sun = diffuse * (0.45 + 0.55 * hh)
    amb = 0.55 + 0.45 * hh
    forward = 0.25 * np.maximum(u @ light.sun_dir.astype(np.float32), 0.0) ** 6
    # creases where the texture is low (dark gaps between puffs), mild bumps where it is high
    shaped = texture - 0.6 * np.abs(texture)
    tex = np.clip(1.0 + 0.45 * shaped + 0.1, 0.25, 2.0)
    col = (sun + forward)[:, None] * light.sun_rgb.astype(np.float32)[None] + amb[:, None] * (
        light.ambient_rgb.astype(np.float32)[None] * 1.1
    )
    return (0.92 * col * tex[:, None]).astype(np.float32)
