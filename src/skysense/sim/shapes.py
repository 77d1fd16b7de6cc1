"""Cloud shapes of the newer styles, as blobs: sphere unions, towers and stratocumulus layers.

Written apart from ``clouds.py`` on purpose (domain randomization wants looks that were not
derived from the original one): a sphere-union cumulus grows cauliflower by recursion
(spheres on the upper half of spheres) over a flat base; a towering cumulus stacks leaning
levels of spheres and may spread an anvil; a stratocumulus layer is a jittered grid of
flattened cells, thinned by a coverage noise so the layer breaks into clumps and gaps.

Every shape lies on a flat base (no blob reaches below ``base_d``), as real cumulus bases do.
"""

from __future__ import annotations

import numpy as np

from skysense.sim.clouds import Blobs, sample_lumps
from skysense.sim.noise import WaveNoise


def make_blobs(
    rng: np.random.Generator, centers: list, axes: list, density: float, obj: int
) -> Blobs:
    """Blobs from lists of centres (3,) and semi-axes (3,), yaw, phases and lumps drawn here."""
    n = len(centers)
    return Blobs(
        centers=np.asarray(centers, float).reshape(n, 3),
        axes=np.asarray(axes, float).reshape(n, 3),
        yaw=rng.uniform(0, np.pi, n),
        density=density * rng.uniform(0.85, 1.15, n),
        obj=np.full(n, obj, dtype=int),
        phase=rng.uniform(0, 2 * np.pi, n),
        lumps=sample_lumps(rng, n),
    )


def _upward(rng: np.random.Generator, bias: float) -> np.ndarray:
    """A random unit direction (NED) tilted up by ``bias`` (0: any, 1: mostly up)."""
    d = rng.normal(size=3)
    d[2] = -abs(d[2]) - bias
    return d / np.linalg.norm(d)


def _sprout(
    rng: np.random.Generator,
    centers: list,
    axes: list,
    parent: np.ndarray,
    r: float,
    count: int,
    scale: tuple[float, float],
    base_d: float,
) -> list[tuple[np.ndarray, float]]:
    """Add ``count`` spheres on the upper half of a sphere (parent, r); returns them."""
    out = []
    for _ in range(count):
        rc = r * rng.uniform(*scale)
        c = parent + _upward(rng, 0.35) * r * 0.78
        if c[2] + rc > base_d:
            continue  # would hang below the flat base
        centers.append(c)
        axes.append(np.array([rc, rc, rc]))
        out.append((c, rc))
    return out


def sphere_cumulus(
    rng: np.random.Generator,
    base: np.ndarray,
    width: float,
    height: float,
    obj: int,
    density: float,
) -> Blobs:
    """A cumulus as a union of spheres: a dome of cores, then two generations of sprouts.

    Args:
        base: (3,) NED point at the centre of the flat cloud base.
        width: rough horizontal extent, metres.
        height: rough vertical extent, metres.
        obj: object index of every blob.
        density: extinction inside the spheres, 1/m.
    """
    base = np.asarray(base, float)
    base_d = float(base[2])
    centers: list = []
    axes: list = []
    cores = []
    r0 = 0.26 * width
    for i in range(int(rng.integers(4, 9))):
        z = 0.0 if i == 0 else rng.uniform() ** 1.3
        r = min(r0 * (1 - 0.35 * z) * rng.uniform(0.75, 1.1), 0.6 * height)
        spread = max(0.5 * width - r, 0.0) * (1 - 0.5 * z)
        ang, rad = rng.uniform(0, 2 * np.pi), spread * np.sqrt(rng.uniform())
        up = r * 0.55 + z * max(height - 2 * r, 0.0)
        c = base + np.array([rad * np.cos(ang), rad * np.sin(ang), -up])
        centers.append(c)
        axes.append(np.array([r, r, min(r, up * 0.98)]))  # flattened to the base
        cores.append((c, r))
    for c, r in cores:
        kids = _sprout(rng, centers, axes, c, r, int(rng.integers(2, 6)), (0.35, 0.55), base_d)
        for kc, kr in kids:
            if base_d - kc[2] > 0.4 * height:
                _sprout(rng, centers, axes, kc, kr, int(rng.integers(0, 3)), (0.35, 0.55), base_d)
    return make_blobs(rng, centers, axes, density, obj)


def towering_cumulus(
    rng: np.random.Generator,
    base: np.ndarray,
    width: float,
    height: float,
    obj: int,
    density: float,
    anvil: bool,
) -> Blobs:
    """A towering cumulus (or cumulonimbus with ``anvil``): leaning levels, bulges, a crown.

    Args:
        base: (3,) NED point at the centre of the base; width, height: extents in metres.
        anvil: spread flat, wide ellipsoids at the top, downwind of the lean.
    """
    base = np.asarray(base, float)
    base_d = float(base[2])
    lean = rng.normal(0.0, 0.1, 2)
    n_lv = int(np.clip(round(height / (0.3 * width)), 4, 14))
    centers: list = []
    axes: list = []
    top, r_top = base, 0.3 * width
    for j in range(n_lv):
        z = j / (n_lv - 1)
        r_lv = 0.36 * width * (1 - 0.3 * z)
        up = r_lv * 0.6 + z * max(height - 1.6 * r_lv, 0.0)
        axis_c = base + np.array([lean[0] * up, lean[1] * up, -up])
        for _ in range(int(rng.integers(2, 5))):
            r = r_lv * rng.uniform(0.75, 1.05)
            off = rng.uniform(-0.35, 0.35, 2) * width * 0.5
            c = axis_c + np.array([off[0], off[1], rng.uniform(-0.15, 0.15) * r])
            c[2] = min(c[2], base_d - 0.6 * r)
            centers.append(c)
            axes.append(np.array([r, r, min(r, (base_d - c[2]) * 0.98)]))
            # bulges on the flanks: the tower's surface is lumpy at every level
            for _ in range(int(rng.integers(1, 4))):
                a = rng.uniform(0, 2 * np.pi)
                d = np.array([np.cos(a), np.sin(a), rng.uniform(-0.6, 0.1)])
                rb = r * rng.uniform(0.3, 0.5)
                bc = c + d / np.linalg.norm(d) * r * 0.8
                if bc[2] + rb <= base_d:
                    centers.append(bc)
                    axes.append(np.array([rb, rb, rb]))
        top, r_top = axis_c, r_lv
    crown = _sprout(rng, centers, axes, top, r_top, int(rng.integers(6, 12)), (0.3, 0.5), base_d)
    for kc, kr in crown:
        _sprout(rng, centers, axes, kc, kr, int(rng.integers(1, 4)), (0.35, 0.55), base_d)
    if anvil:
        d = lean / max(np.linalg.norm(lean), 1e-6)
        for _ in range(int(rng.integers(3, 6))):
            off = d * width * rng.uniform(0.2, 1.0) + rng.normal(0, 0.2, 2) * width
            c = top + np.array([off[0], off[1], -r_top * rng.uniform(0.6, 0.9)])
            centers.append(c)
            axes.append(
                np.array(
                    [
                        width * rng.uniform(0.8, 1.8),
                        width * rng.uniform(0.6, 1.3),
                        height * rng.uniform(0.03, 0.06),
                    ]
                )
            )
    return make_blobs(rng, centers, axes, density, obj)


def stratocumulus_layer(
    rng: np.random.Generator,
    cells_xy: np.ndarray,
    layer_d: float,
    thickness: float,
    spacing: float,
    first_obj: int,
    density: float,
) -> list[Blobs]:
    """One object per cell: a few flattened ellipsoids under a heap of rounder turrets.

    Args:
        cells_xy: (C, 2) north/east centres of the cells, metres.
        layer_d: down coordinate of the layer's (flat) base; thickness: its depth, metres.
        spacing: the cell grid spacing (cells are 0.55-1.0 of it across).
        first_obj: object index of the first cell (then one more per cell).
        density: extinction inside the cells, 1/m.
    """
    out = []
    for k, (cn, ce) in enumerate(np.asarray(cells_xy, float)):
        size = spacing * rng.uniform(0.55, 1.0)
        th = thickness * rng.uniform(0.6, 1.0)
        centers, axes = [], []
        for _ in range(int(rng.integers(2, 5))):
            rh = size * rng.uniform(0.2, 0.38)
            rv = th * rng.uniform(0.25, 0.45)
            off = rng.uniform(-0.32, 0.32, 2) * size
            centers.append([cn + off[0], ce + off[1], layer_d - rv])
            axes.append([rh * rng.uniform(0.8, 1.25), rh * rng.uniform(0.8, 1.25), rv])
        for _ in range(int(rng.integers(2, 5))):
            rt = th * rng.uniform(0.3, 0.5)
            off = rng.uniform(-0.3, 0.3, 2) * size
            centers.append([cn + off[0], ce + off[1], layer_d - th + rt * 1.1])
            axes.append([rt * rng.uniform(1.2, 2.0), rt * rng.uniform(1.2, 2.0), rt])
        out.append(make_blobs(rng, centers, axes, density, first_obj + k))
    return out


def layer_cells(
    rng: np.random.Generator, center_xy: np.ndarray, radius: float, spacing: float, cover: float
) -> np.ndarray:
    """(C, 2) jittered grid points within ``radius`` of ``center_xy``, thinned to ``cover``.

    A low-frequency noise decides where the layer is open (so it breaks into clumps and
    lanes rather than a uniform sprinkle); ``cover`` is the share of cells kept.
    """
    n = int(np.ceil(radius / spacing))
    g = (np.arange(-n, n + 1) * spacing).astype(float)
    pts = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    pts += rng.uniform(-0.35, 0.35, pts.shape) * spacing + np.asarray(center_xy, float)[None]
    pts = pts[np.linalg.norm(pts - center_xy, axis=1) <= radius]
    field = WaveNoise.sample(rng, (3 * spacing, 25 * spacing), n_waves=10, dims=2, roughness=0.8)
    v = field(pts) + rng.normal(0, 0.35, len(pts))
    return pts[v > np.quantile(v, 1.0 - cover)] if len(pts) else pts
