"""Grounds other than farmland: sea, snow, mountains and city, as procedural textures.

The ground stays the flat plane ``down = terrain.ground_d`` (rays, haze and depth are
unchanged); each kind is a shader of ground points with its own noises, drawn by
``make_ground``. Mountains get their relief from the shading of a ridged height field's
normals, the sea its glint from reflecting the sky (sun included) about wave normals. Every
pattern fades to its mean colour where it would be finer than a few pixels, like the farmland.

Shader signature (N ground points)::

    shader(pts (N, 2) north/east metres, footprint (N,) metres per pixel, u (N, 3) unit view
           rays NED, terrain, light) -> (N, 3) float32 lit linear RGB (before haze)
"""

from __future__ import annotations

from collections.abc import Callable
from statistics import NormalDist

import numpy as np

from skysense.sim.noise import WaveNoise
from skysense.sim.shading import _hash2, sky_rgb
from skysense.sim.world import Lighting, Terrain, smoothstep

_CHUNK = 1 << 15
_SNOW = np.array([0.84, 0.86, 0.91], np.float32)
_ROCK = np.array([0.13, 0.12, 0.11], np.float32)
_MEADOW = np.array([0.10, 0.16, 0.05], np.float32)
_CONIFER = np.array([0.03, 0.06, 0.03], np.float32)
_SEA = np.array([0.004, 0.022, 0.035], np.float32)
_SAND = np.array([0.45, 0.40, 0.28], np.float32)
_ASPHALT = np.array([0.07, 0.07, 0.075], np.float32)
_PARK = np.array([0.07, 0.14, 0.05], np.float32)
_ROOFS = np.array(
    [
        [0.40, 0.39, 0.37],
        [0.24, 0.23, 0.22],
        [0.30, 0.15, 0.11],
        [0.15, 0.145, 0.14],
        [0.52, 0.51, 0.49],
        [0.28, 0.23, 0.18],
        [0.20, 0.20, 0.21],
    ],
    np.float32,
)


def _thr(share: float) -> float:
    """The threshold a unit-variance noise exceeds on ``share`` of the ground."""
    return NormalDist().inv_cdf(1.0 - float(np.clip(share, 1e-4, 1 - 1e-4)))


def _fade(period_m: float | np.ndarray, footprint: np.ndarray, px: float = 3.0) -> np.ndarray:
    """(N, 1) weight of a pattern of ``period_m``: 1 when it spans many pixels, 0 below ~px."""
    return np.clip(period_m / (px * footprint) - 0.5, 0.0, 1.0)[:, None].astype(np.float32)


def noise_value_grad(
    noise: WaveNoise, pts: np.ndarray, footprint: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A stacked 2D noise and its gradient, with the same footprint fade as ``WaveNoise``.

    Returns:
        values (N, M) and gradients (N, M, 2) in 1/m, float32.
    """
    k = noise.wavevectors.astype(np.float32)
    amp = noise.amplitudes.reshape(len(noise.phases), -1).astype(np.float32)
    ph0 = np.mod(noise.phases, 2 * np.pi).astype(np.float32)
    wl = noise.wavelengths.astype(np.float32)
    n, m = len(pts), amp.shape[1]
    val = np.empty((n, m), np.float32)
    grad = np.empty((n, m, 2), np.float32)
    for s in range(0, n, _CHUNK):
        p = pts[s : s + _CHUNK].astype(np.float32)
        ph = p @ k.T + ph0
        w = np.clip(
            (wl[None] / np.maximum(footprint[s : s + _CHUNK, None], 1e-6) - 2.0) * 0.5, 0, 1
        )
        val[s : s + _CHUNK] = (np.sin(ph) * w) @ amp
        cw = np.cos(ph) * w
        for j in range(m):
            grad[s : s + _CHUNK, j] = (cw * amp[:, j]) @ k
    return val, grad


def _flat_light(light: Lighting) -> np.ndarray:
    """(1, 3) light on level ground: sun by its elevation plus sky (as the farmland uses)."""
    sun_up = max(float(-light.sun_dir[2]), 0.0)
    return (light.sun_rgb * (0.15 + 0.85 * sun_up) * 0.9 + light.ambient_rgb * 0.7).astype(
        np.float32
    )[None]


def sea_rgb(pts, footprint, u, terrain: Terrain, light: Lighting) -> np.ndarray:
    """Sea: dark water plus the sky reflected about wave normals (Fresnel), foam and islands.

    ``landuse`` channels: island noise (threshold ``terrain.water``), wave slopes, foam.
    """
    val, grad = noise_value_grad(terrain.landuse, pts, footprint)
    slope = 0.09 * grad[:, 1]  # wave slope field from the wave noise's gradient
    nrm = np.column_stack([-slope[:, 0], -slope[:, 1], -np.ones(len(pts), np.float32)])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    udn = np.einsum("ij,ij->i", u, nrm)
    refl = u - 2.0 * udn[:, None] * nrm
    refl[:, 2] = np.minimum(refl[:, 2], -1e-3)
    refl /= np.linalg.norm(refl, axis=1, keepdims=True)
    fres = 0.02 + 0.98 * (1.0 - np.clip(-udn, 0.0, 1.0)) ** 5
    lit = _flat_light(light)
    col = (1 - fres)[:, None] * _SEA[None] * lit * 3.0 + fres[:, None] * sky_rgb(refl, light)
    foam = smoothstep(2.0, 2.6, val[:, 2])[:, None] * _fade(6.0, footprint)
    col = col * (1 - foam) + 0.75 * lit * foam
    land = val[:, 0] - terrain.water
    beach = (smoothstep(0.0, 0.04, land) * (1 - smoothstep(0.04, 0.12, land)))[:, None]
    green = _MEADOW[None] * (1.0 + 0.3 * val[:, 2:3]) * lit
    island = (land > 0)[:, None]
    return np.where(island, beach * _SAND[None] * lit + (1 - beach) * green, col).astype(np.float32)


def snow_rgb(pts, footprint, u, terrain: Terrain, light: Lighting) -> np.ndarray:
    """Snowfields with drifts; rock outcrops, snowy conifer forest and frozen lakes.

    ``landuse`` channels: rock (threshold ``town``), forest (``forest``), lakes (``water``),
    drifts, detail.
    """
    f = terrain.landuse(pts, footprint)
    rock, forest, lake, drift, detail = (f[:, i] for i in range(5))
    col = _SNOW[None] * (0.93 + 0.05 * drift + 0.03 * detail)[:, None]
    # conifers: dark, with snow between the trees where they are resolved
    speckle = smoothstep(-0.3, 0.6, detail)[:, None] * _fade(8.0, footprint)
    trees = _CONIFER[None] * (1 - 0.6 * speckle) + _SNOW[None] * 0.6 * speckle
    col = np.where((forest > terrain.forest)[:, None], trees, col)
    # rock outcrops, dusted with snow towards their edges
    rk = _ROCK[None] * (0.8 + 0.3 * detail[:, None])
    bare = smoothstep(terrain.town, terrain.town + 0.5, rock)[:, None]
    col = col * (1 - bare) + (0.7 * rk + 0.3 * col) * bare
    ice = np.array([0.42, 0.48, 0.55], np.float32)[None] * (1.0 + 0.05 * detail[:, None])
    col = np.where((lake > terrain.water)[:, None], ice, col)
    return (col * _flat_light(light)).astype(np.float32)


def mountains_rgb(pts, footprint, u, terrain: Terrain, light: Lighting) -> np.ndarray:
    """Mountains: a two-octave ridged height field shaded by its normals; forest, meadow, rock
    and snow caps.

    Height is ``relief * (0.7 r1**2 + 0.3 r2**2)`` with ``r = max(1 - |n| / 2, 0)`` of two
    noises (broad ridges and their spurs), ``relief`` in ``terrain.parcel_m`` (metres). Snow
    lies above the snowline ``terrain.snow`` (relative height) where the slope is not too
    steep. ``landuse`` channels: ridges, spurs, vegetation, colour detail (colour only:
    plane-wave detail in the normals shows as ripples).
    """
    val, grad = noise_value_grad(terrain.landuse, pts, footprint)
    rel = np.zeros(len(pts), np.float32)
    dh = np.zeros((len(pts), 2), np.float32)
    for ch, w in ((0, 0.7), (1, 0.3)):
        ridge = np.clip(1.0 - 0.5 * np.abs(val[:, ch]), 0.0, 1.0)
        rel += w * ridge**2
        dh += (terrain.parcel_m * w * ridge * -np.sign(val[:, ch]))[:, None] * grad[:, ch]
    nrm = np.column_stack([-dh[:, 0], -dh[:, 1], -np.ones(len(pts), np.float32)])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    steep = 1.0 + nrm[:, 2]  # 0 flat, towards 1 vertical
    veg, detail = val[:, 2], val[:, 3]
    green = np.where((veg > 0.0)[:, None], _CONIFER[None], _MEADOW[None])
    high = smoothstep(0.25, 0.5, rel + 0.05 * detail)[:, None]
    rock = _ROCK[None] * (1.0 + 0.25 * detail[:, None])
    col = green * (1 - high) + rock * high
    rocky = smoothstep(0.15, 0.35, steep)[:, None]
    col = col * (1 - rocky) + rock * rocky
    line = terrain.snow + 0.06 * detail
    snow = (smoothstep(line, line + 0.05, rel) * (1 - smoothstep(0.3, 0.5, steep)))[:, None]
    col = col * (1 - snow) + _SNOW[None] * snow
    ndl = np.maximum(nrm @ light.sun_dir.astype(np.float32), 0.0)
    sky = 0.6 * (0.6 + 0.4 * -nrm[:, 2])
    lit = (
        ndl[:, None] * light.sun_rgb.astype(np.float32)[None] * 1.05
        + sky[:, None] * (light.ambient_rgb.astype(np.float32)[None])
    )
    return (col * lit).astype(np.float32)


def city_rgb(pts, footprint, u, terrain: Terrain, light: Lighting) -> np.ndarray:
    """A city: a rotated street grid of blocks (``parcel_m``), each split into roofs or a park.

    ``landuse`` channels: density (parks grow where it is below ``terrain.town``), detail.
    """
    f = terrain.landuse(pts, footprint)
    density, detail = f[:, 0], f[:, 1]
    ang = (terrain.seed % 360) * np.pi / 180.0
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    q = pts @ rot
    block = terrain.parcel_m
    street = 0.11 * block
    bi, bj = np.floor(q[:, 0] / block), np.floor(q[:, 1] / block)
    lx, ly = q[:, 0] - bi * block, q[:, 1] - bj * block
    edge = np.minimum(np.minimum(lx, block - lx), np.minimum(ly, block - ly))
    hb = _hash2(bi, bj, terrain.seed)
    split = 2 + (hb * 3).astype(int)  # 2 to 4 roofs a side
    sub = block / split
    hr = _hash2(
        np.floor(q[:, 0] / sub) * 7 + bj, np.floor(q[:, 1] / sub) * 3 + bi, terrain.seed + 5
    )
    roof = _ROOFS[np.minimum((hr * len(_ROOFS)).astype(int), len(_ROOFS) - 1)]
    roof = roof * (0.85 + 0.3 * _hash2(bi * 3, bj * 5, terrain.seed + 9))[:, None]
    rf = _fade(sub, footprint)
    roof = roof * rf + _ROOFS.mean(axis=0)[None] * (1 - rf)
    park_p = 0.06 + 0.6 * smoothstep(terrain.town, terrain.town - 1.2, density)
    green = _PARK[None] * (1.0 + 0.3 * detail[:, None])
    park_share = np.clip(park_p, 0.0, 1.0)[:, None]
    bf = _fade(block, footprint)  # whole blocks fade to the mix of roofs and parks
    col = np.where((hb < park_p)[:, None], green, roof) * bf + (
        green * park_share + roof * (1 - park_share)
    ) * (1 - bf)
    sf = _fade(street, footprint, px=2.0)
    on_street = (edge < street / 2)[:, None]
    mean_street = 2 * street / block
    col = np.where(on_street & (sf > 0), _ASPHALT[None], col) * sf + (1 - sf) * (
        col * (1 - mean_street) + _ASPHALT[None] * mean_street
    )
    return (0.8 * col * _flat_light(light)).astype(np.float32)


Shader = Callable[..., np.ndarray]
#: ground kind -> shader (``farmland`` is ``shading.ground_rgb``, called by the renderer)
GROUND_SHADERS: dict[str, Shader] = {
    "sea": sea_rgb,
    "snow": snow_rgb,
    "mountains": mountains_rgb,
    "city": city_rgb,
}


def _n2(rng: np.random.Generator, wl: tuple[float, float], n: int, rough: float, **kw):
    return WaveNoise.sample(rng, wl, n_waves=n, dims=2, roughness=rough, **kw)


def make_ground(rng: np.random.Generator, kind: str, ground_d: float) -> Terrain:
    """A ground of ``kind`` at ``down = ground_d``: its noises and shares, all drawn here.

    The Terrain fields keep their names across kinds; what each kind reads is in its
    shader's docstring (e.g. ``parcel_m`` is the city's block size and the mountains' relief).
    """
    from skysense.sim.world import make_terrain

    if kind == "farmland":
        return make_terrain(rng, ground_d)
    seed = int(rng.integers(0, 2**31 - 1))
    if kind == "sea":
        noises = [
            _n2(rng, (2000.0, 20000.0), 8, 0.7),
            _n2(rng, (1.5, 90.0), 16, 0.9, stretch=(1.0, 2.5)),
            _n2(rng, (2.0, 60.0), 8, 0.5),
        ]
        share = rng.uniform(0.0, 0.12) if rng.uniform() < 0.5 else 0.0
        return Terrain(
            float(ground_d),
            WaveNoise.stack(noises),
            1.0,
            _thr(share) if share else 99.0,
            0.0,
            0.0,
            0.0,
            seed,
            kind,
        )
    if kind == "snow":
        noises = [_n2(rng, (300.0, 6000.0), 8, 0.7) for _ in range(3)]
        noises += [_n2(rng, (40.0, 3000.0), 8, 0.7), _n2(rng, (3.0, 200.0), 10, 0.5)]
        return Terrain(
            float(ground_d),
            WaveNoise.stack(noises),
            1.0,
            _thr(rng.uniform(0.0, 0.06)),
            _thr(rng.uniform(0.03, 0.2)),
            _thr(rng.uniform(0.0, 0.3)),
            0.0,
            seed,
            kind,
        )
    if kind == "mountains":
        noises = [
            _n2(rng, (2500.0, 16000.0), 12, 1.2),
            _n2(rng, (600.0, 3500.0), 12, 1.2),
            _n2(rng, (300.0, 5000.0), 8, 0.7),
            _n2(rng, (20.0, 600.0), 12, 0.8),
        ]
        return Terrain(
            float(ground_d),
            WaveNoise.stack(noises),
            float(rng.uniform(900, 2200)),
            0.0,
            0.0,
            0.0,
            float(rng.uniform(0.45, 0.8)),
            seed,
            kind,
        )
    if kind == "city":
        noises = [_n2(rng, (1500.0, 15000.0), 8, 0.7), _n2(rng, (4.0, 200.0), 10, 0.5)]
        return Terrain(
            float(ground_d),
            WaveNoise.stack(noises),
            float(rng.uniform(70, 170)),
            0.0,
            _thr(rng.uniform(0.3, 0.8)),
            0.0,
            0.0,
            seed,
            kind,
        )
    raise ValueError(f"unknown ground kind {kind!r}")
