"""Cloud appearance models: opacity and lit colour of cloud pixels, one function per look.

A look maps what the ray caster found for each cloud pixel to the pixel's opacity and linear
RGB colour (before haze). Each look modulates optical depth with its texture in its own way,
so edges break up differently, and lights the surface with its own model; the mask follows
whatever opacity the look computes (``render.CLOUD_ALPHA``), so it stays exact for every look.

Every look scales optical depth by at least ``MIN_TAU_SCALE``: the renderer skips shading
the background behind pixels that stay opaque under that scale.

Signature of a look (N cloud pixels)::

    look(tau (N,) float64 optical depth before texture, normals (N, 3) unit NED,
         rel_height (N,) 0 at the cloud base .. 1 at its top, texture (N,) ~unit variance,
         u (N, 3) float32 unit view rays NED, light) -> (alpha (N,) float32, rgb (N, 3) float32)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skysense.sim.shading import cloud_rgb
from skysense.sim.world import Lighting, smoothstep

#: the smallest factor any look multiplies optical depth by (``exp(-0.7 * 2.5)``)
MIN_TAU_SCALE = float(np.exp(-1.75))

Look = Callable[..., tuple[np.ndarray, np.ndarray]]


def _f32(light: Lighting) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sun direction, sun, ambient and zenith colours as float32 rows for broadcasting."""
    return (
        light.sun_dir.astype(np.float32),
        light.sun_rgb.astype(np.float32)[None],
        light.ambient_rgb.astype(np.float32)[None],
        light.zenith_rgb.astype(np.float32)[None],
    )


def _alpha(tau: np.ndarray, texture: np.ndarray, gain: float, clip: float) -> np.ndarray:
    """Opacity ``1 - exp(-tau * exp(gain * clip(texture)))``: patchy where the texture is low.

    ``gain * clip`` must stay at most 1.75 (``MIN_TAU_SCALE``; a test checks every look).
    """
    return (-np.expm1(-tau * np.exp(gain * np.clip(texture, -clip, clip)))).astype(np.float32)


def cumulus_look(tau, normals, rel_height, texture, u, light):
    """The original look (``shading.cloud_rgb``); the operations are kept exactly as they were."""
    t = tau * np.exp(0.7 * np.clip(texture, -2.5, 2.5))
    a = (-np.expm1(-t)).astype(np.float32)
    return a, cloud_rgb(normals, rel_height, texture, u, light)


def puffy_look(tau, normals, rel_height, texture, u, light):
    """Sphere-union cumulus: wrapped diffuse sun, hemisphere sky light and translucent edges.

    The sky lights a surface by how much it faces up (sky colour) against a dim bounce from
    below, instead of one ambient colour; thin edges towards the sun glow. Dark creases come
    from the (fine) texture.
    """
    sun_dir, sun, amb, zen = _f32(light)
    hor = light.horizon_rgb.astype(np.float32)[None]
    ndl = normals @ sun_dir
    wrap = np.clip((ndl + 0.25) / 1.25, 0.0, 1.0) ** 1.5
    h = np.clip(rel_height, 0.0, 1.0)
    up = 0.5 - 0.5 * normals[:, 2]  # 1 facing the zenith, 0 facing the ground
    sky = (0.5 * zen + 0.5 * hor) * 1.2 * up[:, None] + amb * 0.45 * (1.0 - up)[:, None]
    behind = np.maximum(u @ sun_dir, 0.0) ** 3
    trans = 0.4 * behind * np.exp(-0.3 * tau).astype(np.float32)
    crease = 0.6 + 0.4 * smoothstep(-1.6, 0.4, texture)
    col = (1.1 * wrap * (0.5 + 0.5 * h) + trans)[:, None] * sun + sky * (0.6 + 0.4 * h)[:, None]
    return _alpha(tau, texture, 0.45, 2.5), (0.95 * col * crease[:, None]).astype(np.float32)


def backlit_look(tau, normals, rel_height, texture, u, light):
    """Cumulus with the sun behind it: dark slate-grey bodies with bright, thin edges.

    Light scattered forward (Henyey–Greenstein phase, g = 0.6) reaches the camera only
    through the thin parts of the cloud, so the glow falls off with optical depth: a silver
    lining along the silhouette, strongest near the sun. The faces the camera sees are in
    their own shadow, lit by a cool, greyed sky. (The backlit style's clouds are optically
    thin near their edges so that the lining has some width.)
    """
    sun_dir, sun, amb, _ = _f32(light)
    t = tau * np.exp(0.6 * np.clip(texture, -2.5, 2.5))
    g = 0.6
    cosv = np.clip(u @ sun_dir, -1.0, 1.0)
    phase = (1 - g * g) / (1 + g * g - 2 * g * cosv) ** 1.5
    limb = 1.0 - np.abs(np.einsum("ij,ij->i", normals, u))
    lining = 0.45 * phase * np.exp(-0.4 * t).astype(np.float32) * (0.85 + 0.15 * limb)
    h = np.clip(rel_height, 0.0, 1.0)
    lit = 0.5 * np.maximum(normals @ sun_dir, 0.0) * (0.4 + 0.6 * h)
    grey = amb.mean() * np.array([[0.92, 0.97, 1.08]], np.float32)
    core = (0.16 + 0.22 * h) * (0.7 + 0.3 * smoothstep(-1.5, 1.0, texture))
    white_sun = 0.5 * sun + 0.5 * sun.mean()
    col = (lining + lit)[:, None] * white_sun + core[:, None] * grey
    return (-np.expm1(-t)).astype(np.float32), col.astype(np.float32)


def towering_look(tau, normals, rel_height, texture, u, light):
    """Towering cumulus: a hard terminator, brilliant tops, blue-grey shadowed flanks, dark base."""
    sun_dir, sun, amb, zen = _f32(light)
    ndl = normals @ sun_dir
    diff = smoothstep(-0.15, 0.35, ndl)
    h = np.clip(rel_height, 0.0, 1.0)
    base = 0.5 + 0.5 * smoothstep(0.0, 0.2, h)
    shade = np.clip(1.0 + 0.35 * texture, 0.55, 1.5)
    sky = 0.6 * amb + 0.5 * zen
    col = (1.05 * diff * (0.55 + 0.45 * h))[:, None] * sun + ((0.45 + 0.35 * h) * base)[
        :, None
    ] * sky
    return _alpha(tau, texture, 0.5, 2.5), (col * shade[:, None]).astype(np.float32)


def stratocumulus_look(tau, normals, rel_height, texture, u, light):
    """Broken stratocumulus: sunlit tops, grey undersides that brighten where the cells are thin.

    Seen from below with the sun above, light comes through the thin parts of a cell, so its
    edges are lighter than its thick centre; from above the tops are lit like cumulus. A strong
    texture on optical depth breaks the cells' edges, and darkens their thick parts.
    """
    sun_dir, sun, amb, _ = _f32(light)
    ndl = normals @ sun_dir
    diffuse = np.clip((ndl + 0.3) / 1.3, 0.0, 1.0)
    h = np.clip(rel_height, 0.0, 1.0)
    thin = np.exp(-0.3 * tau).astype(np.float32)
    through = np.clip(u @ sun_dir + 0.3, 0.0, 1.0) * 0.55 * thin
    from_below = np.clip(-u[:, 2] * 3.0, 0.0, 1.0)  # looking up at the cells' undersides
    dark = 1.0 - 0.55 * from_below * (1.0 - thin)
    tex = 0.55 + 0.45 * smoothstep(-1.5, 1.5, texture)
    col = (diffuse * (0.3 + 0.7 * h) * (1 - 0.6 * from_below) + through)[:, None] * sun + (
        0.5 + 0.45 * h
    )[:, None] * amb
    return _alpha(tau, texture, 0.8, 2.1), (col * (0.95 * tex * dark)[:, None]).astype(np.float32)


#: look name -> function (``World.look`` names one)
LOOKS: dict[str, Look] = {
    "cumulus": cumulus_look,
    "puffy": puffy_look,
    "backlit": backlit_look,
    "towering": towering_look,
    "stratocumulus": stratocumulus_look,
}
