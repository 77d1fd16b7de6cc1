"""Random worlds for each cloud style, and the scene components (sun, ground, roll).

``style_world`` is ``sampling.sample_world`` for ``cumulus`` (the original, unchanged draws)
and one sampler per newer style otherwise; each newer style chooses its own clouds, light,
visibility and texture scale, and places its clouds in the camera's view. Labelled clouds
stay within 45 % of the visibility (at least 17 % contrast left), so a masked cloud shows.
"""

from __future__ import annotations

import numpy as np

from skysense.geometry import Pose
from skysense.sim.clouds import Blobs, blobs_box
from skysense.sim.noise import WaveNoise
from skysense.sim.sampling import (
    View,
    WorldConfig,
    _cirrus,
    _log_uniform,
    _view_ray,
    sample_world,
)
from skysense.sim.shapes import (
    layer_cells,
    sphere_cumulus,
    stratocumulus_layer,
    towering_cumulus,
)
from skysense.sim.world import CloudObject, Lighting, World, make_lighting, make_terrain

#: share of the visibility within which a labelled cloud is placed
_VIS_SHARE = 0.45


def view_azimuth_deg(pose: Pose) -> float:
    """Azimuth of the optical axis (degrees from north towards east)."""
    ax = pose.optical_axis
    return float(np.degrees(np.arctan2(ax[1], ax[0])))


def sun_angle_deg(light: Lighting, pose: Pose) -> float:
    """Angle between the optical axis and the sun (0: looking straight into it), degrees."""
    c = float(np.clip(light.sun_dir @ pose.optical_axis, -1.0, 1.0))
    return float(np.degrees(np.arccos(c)))


def whole_sky_sun(rng: np.random.Generator, pose: Pose) -> Lighting:
    """A sun anywhere in the sky: uniform over the sky's solid angle down to 4° below the
    horizon, or (30 %) low and within 35° of the view direction, where glare and backlit
    clouds are (the part of the sky the original range rarely put in front of the camera)."""
    if rng.uniform() < 0.3:
        el = rng.uniform(-2.0, 30.0)
        az = view_azimuth_deg(pose) + rng.uniform(-35.0, 35.0)
    else:
        el = np.degrees(np.arcsin(rng.uniform(np.sin(np.radians(-4.0)), 1.0)))
        az = rng.uniform(0.0, 360.0)
    return make_lighting(float(el), float(az))


def horizon_roll_deg(rng: np.random.Generator) -> float:
    """Camera roll about the line of sight for the ``roll`` effect, degrees."""
    return float(rng.uniform(-45.0, 45.0))


def _farmland(rng: np.random.Generator, ground_d: float):
    return make_terrain(
        rng,
        ground_d,
        water=rng.uniform(0.02, 0.25),
        town=rng.uniform(0.02, 0.2),
        forest=rng.uniform(0.1, 0.5),
    )


def _assemble(
    rng: np.random.Generator,
    view: View,
    parts: list[tuple[str, Blobs]],
    lighting: Lighting,
    vis: float,
    texture: WaveNoise,
    look: str,
    p_cirrus: float,
) -> World:
    """A World from (kind, blobs) parts (object indices already set), with optional cirrus."""
    objects, blobs = [], []
    for kind, b in parts:
        if len(b):
            lo, hi = blobs_box(b)
            objects.append(CloudObject(f"{kind}{len(objects)}", kind, tuple(lo), tuple(hi)))
            blobs.append(b)
    # renumber: dropped (empty) parts must not leave gaps in the object indices
    for k, b in enumerate(blobs):
        b.obj[:] = k
    cirrus = []
    if rng.uniform() < p_cirrus:
        layer = _cirrus(rng, view, len(objects))
        if layer is not None:
            c = view.pose.C
            lo = (c[0] - 3e4, c[1] - 3e4, layer.layer_d - 50)
            objects.append(
                CloudObject("cirrus", "cirrus", lo, (lo[0] + 6e4, lo[1] + 6e4, lo[2] + 100))
            )
            cirrus.append(layer)
    return World(
        Blobs.concat(blobs),
        tuple(objects),
        tuple(cirrus),
        lighting,
        _farmland(rng, view.ground_d),
        vis,
        texture,
        look=look,
    )


def _base_in_view(
    rng: np.random.Generator, view: View, dist: float, height: float, base_agl: float | None
) -> np.ndarray:
    """A cloud-base centre: along a random view ray at ``dist``, the base above the ground."""
    p = view.pose.C + dist * _view_ray(rng, view)
    if base_agl is not None:
        p[2] = view.ground_d - base_agl
    else:
        p[2] = min(p[2] + height / 2, view.ground_d - 150.0)
    return p


def _puffy(rng: np.random.Generator, view: View) -> World:
    vis = _log_uniform(rng, 20000.0, 120000.0)
    parts = []
    for k in range(int(rng.integers(1, 8))):
        width = _log_uniform(rng, 300.0, 3500.0)
        height = float(np.clip(width * rng.uniform(0.5, 1.1), 200.0, 3000.0))
        dist = max(_log_uniform(rng, 800.0, max(_VIS_SHARE * vis, 900.0)), 1.2 * width)
        base = _base_in_view(rng, view, dist, height, None)
        parts.append(
            ("cumulus", sphere_cumulus(rng, base, width, height, k, rng.uniform(0.02, 0.06)))
        )
    light = make_lighting(rng.uniform(15.0, 70.0), rng.uniform(0.0, 360.0))
    tex = WaveNoise.sample(rng, (4.0, 400.0), n_waves=24, dims=3, roughness=0.5)
    return _assemble(rng, view, parts, light, vis, tex, "puffy", 0.25)


def _backlit(rng: np.random.Generator, view: View) -> World:
    vis = _log_uniform(rng, 25000.0, 100000.0)
    parts = []
    for k in range(int(rng.integers(2, 8))):
        width = _log_uniform(rng, 500.0, 5000.0)
        height = float(np.clip(width * rng.uniform(0.5, 1.2), 300.0, 4000.0))
        dist = max(_log_uniform(rng, 1500.0, max(_VIS_SHARE * vis, 1600.0)), 1.2 * width)
        base = _base_in_view(rng, view, dist, height, None)
        parts.append(
            ("cumulus", sphere_cumulus(rng, base, width, height, k, rng.uniform(0.004, 0.012)))
        )
    az = view_azimuth_deg(view.pose) + rng.uniform(-40.0, 40.0)
    light = make_lighting(rng.uniform(0.0, 18.0), az)
    tex = WaveNoise.sample(rng, (10.0, 1200.0), n_waves=24, dims=3, roughness=0.55)
    return _assemble(rng, view, parts, light, vis, tex, "backlit", 0.15)


def _tower_base(
    rng: np.random.Generator,
    view: View,
    d_range: tuple[float, float],
    top_agl: float,
    base_agl: float,
) -> np.ndarray | None:
    """A tower's base centre where a random view ray meets its height span, or None.

    A ray through a random pixel is followed to the horizontal distances at which it is
    between the tower's base and top; a distance in that span and in ``d_range`` is drawn,
    so some part of the tower is in the picture (tried on up to 12 pixels).
    """
    cam_agl = view.ground_d - float(view.pose.C[2])
    for _ in range(12):
        ray = _view_ray(rng, view, margin=0.0)
        horiz = float(np.hypot(ray[0], ray[1]))
        if horiz < 1e-3:
            continue
        slope = -ray[2] / horiz  # climb per metre of horizontal distance
        lo, hi = d_range
        if abs(slope) > 1e-6:
            bounds = sorted(((base_agl - cam_agl) / slope, (top_agl - cam_agl) / slope))
            lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
        elif not base_agl <= cam_agl <= top_agl:
            continue
        if hi > lo:
            d = _log_uniform(rng, lo, hi) if hi > 1.01 * lo else lo
            p = view.pose.C + d * ray / horiz
            p[2] = view.ground_d - base_agl
            return p
    return None


def _towering(rng: np.random.Generator, view: View) -> World:
    vis = _log_uniform(rng, 40000.0, 150000.0)
    parts = []
    for _ in range(int(rng.integers(1, 4))):
        width = _log_uniform(rng, 1200.0, 4500.0)
        height = float(np.clip(width * rng.uniform(1.6, 3.2), 3000.0, 11000.0))
        base_agl = rng.uniform(600.0, 1800.0)
        d_range = (max(1.5 * width, 4000.0), max(_VIS_SHARE * vis, 1.6 * width, 4100.0))
        base = _tower_base(rng, view, d_range, base_agl + 0.8 * height, base_agl)
        if base is None:
            continue
        anvil = height > 6000.0 and rng.uniform() < 0.4
        tower = towering_cumulus(
            rng, base, width, height, len(parts), rng.uniform(0.03, 0.08), anvil
        )
        parts.append(("cumulonimbus" if anvil else "towering", tower))
    for _ in range(int(rng.integers(0, 5))):
        width = _log_uniform(rng, 300.0, 1500.0)
        dist = max(_log_uniform(rng, 1500.0, max(_VIS_SHARE * vis, 1600.0)), 1.2 * width)
        base = _base_in_view(rng, view, dist, 0.6 * width, None)
        parts.append(("cumulus", sphere_cumulus(rng, base, width, 0.6 * width, len(parts), 0.04)))
    light = make_lighting(rng.uniform(20.0, 75.0), rng.uniform(0.0, 360.0))
    tex = WaveNoise.sample(rng, (15.0, 2500.0), n_waves=28, dims=3, roughness=0.55)
    return _assemble(rng, view, parts, light, vis, tex, "towering", 0.3)


#: most stratocumulus cells a still may hold (the nearest are kept): bounds render time
_MAX_CELLS = 220


def _visible_cells(view: View, cells: np.ndarray, layer_mid: float, spacing: float) -> np.ndarray:
    """The cells whose centre projects within a cell's size of the image, nearest first."""
    pts = np.column_stack([cells, np.full(len(cells), layer_mid)])
    uv, front = view.pose.project(view.camera, pts)
    dist = np.linalg.norm(pts - view.pose.C, axis=1)
    f = view.camera.fx
    pad = f * spacing / np.maximum(dist, 1.0)
    ok = (
        front
        & (uv[:, 0] > -pad)
        & (uv[:, 0] < view.camera.width + pad)
        & (uv[:, 1] > -pad)
        & (uv[:, 1] < view.camera.height + pad)
        & (dist > 0.6 * spacing)
    )
    keep = np.flatnonzero(ok)
    return cells[keep[np.argsort(dist[keep])][:_MAX_CELLS]]


def _stratocumulus(rng: np.random.Generator, view: View) -> World:
    vis = _log_uniform(rng, 30000.0, 120000.0)
    cam_d = float(view.pose.C[2])
    agl = view.ground_d - cam_d
    thickness = rng.uniform(150.0, 600.0)
    below = rng.uniform() < 0.5 and agl > thickness + 700.0
    if below:  # a layer under the camera: its top 200-2000 m down, its base >= 250 m AGL
        top_d = cam_d + rng.uniform(200.0, min(2000.0, agl - thickness - 250.0))
        layer_d = top_d + thickness
    else:
        layer_d = cam_d - rng.uniform(200.0, 1500.0)
    spacing = rng.uniform(500.0, 1600.0)
    radius = min(15000.0, _VIS_SHARE * vis)
    cells = layer_cells(rng, view.pose.C[:2], radius, spacing, rng.uniform(0.35, 0.85))
    cells = _visible_cells(view, cells, layer_d - thickness / 2, spacing)
    blobs = stratocumulus_layer(
        rng, cells, layer_d, thickness, spacing, 0, rng.uniform(0.006, 0.02)
    )
    light = make_lighting(rng.uniform(5.0, 65.0), rng.uniform(0.0, 360.0))
    tex = WaveNoise.sample(rng, (8.0, 900.0), n_waves=28, dims=3, roughness=0.6)
    parts = [("stratocumulus", b) for b in blobs]
    return _assemble(rng, view, parts, light, vis, tex, "stratocumulus", 0.2)


_SAMPLERS = {
    "puffy": _puffy,
    "backlit": _backlit,
    "towering": _towering,
    "stratocumulus": _stratocumulus,
}


def style_world(style: str, rng: np.random.Generator, cfg: WorldConfig, view: View) -> World:
    """A random world of cloud ``style`` placed in ``view``; ``cumulus`` is ``sample_world``."""
    if style == "cumulus":
        return sample_world(rng, cfg, view)
    return _SAMPLERS[style](rng, view)
