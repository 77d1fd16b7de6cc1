"""The renderer: one pure function from (world, camera, pose, time) to image, mask and ids.

The cloud mask is exact by construction: a pixel is cloud when the clouds' opacity along its
ray, ``1 - transmittance`` before haze, is at least ``CLOUD_ALPHA`` (0.5). Haze dims distant
clouds in the image but does not change the mask (the dataset sampler keeps clouds within the
visibility, so labelled clouds are visible).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.sim.blobtrace import SURFACE_ALPHA, blob_inverse_frames, trace_blobs
from skysense.sim.grounds import GROUND_SHADERS
from skysense.sim.looks import LOOKS, MIN_TAU_SCALE
from skysense.sim.shading import (
    cirrus_alpha,
    cirrus_rgb,
    ground_rgb,
    haze_factor,
    sky_rgb,
)
from skysense.sim.world import World

#: a pixel is "cloud" in the mask when the cloud opacity along its ray is at least this
CLOUD_ALPHA = 0.5
#: how far the ground is drawn before it is all haze, metres
_MAX_GROUND_M = 400_000.0


@dataclass
class RenderResult:
    """One rendered frame.

    Attributes:
        image: (H, W, 3) BGR or (H, W) uint8.
        mask: (H, W) bool cloud mask (opacity >= CLOUD_ALPHA).
        instances: (H, W) int32: 0 where no cloud, else 1 + the index into ``world.objects``.
        alpha: (H, W) float32 cloud opacity in [0, 1].
        depth: (H, W) float32 distance along the ray to the cloud surface (where masked) or the
            ground, metres; inf for sky. None unless asked for.
    """

    image: np.ndarray
    mask: np.ndarray
    instances: np.ndarray
    alpha: np.ndarray
    depth: np.ndarray | None = None


@lru_cache(maxsize=8)
def _camera_rays(camera: Camera) -> np.ndarray:
    """Unit camera-frame rays through every pixel centre, (H*W, 3), distortion removed."""
    return camera.pixel_grid_rays().reshape(-1, 3).astype(np.float32)


_LUT_N = 8192
#: tone curve on a square-root grid of linear intensity in [0, 4]: fine steps near black
_TONE_LUT = np.round(
    255.0 * (-np.expm1(-1.6 * (2.0 * np.linspace(0.0, 1.0, _LUT_N)) ** 2)) ** (1.0 / 2.2)
).astype(np.uint8)


def _to_uint8(rgb: np.ndarray, channels: int, h: int, w: int) -> np.ndarray:
    """Linear RGB (P, 3) to 8-bit BGR (H, W, 3), or its luminance (H, W) for one channel.

    The tone curve ``(1 - exp(-1.6 x)) ** (1 / 2.2)`` has a soft shoulder instead of
    clipping, so bright cloud tops keep their texture; it is applied through a lookup table.
    """
    idx = np.sqrt(np.maximum(rgb, 0.0))
    idx *= (_LUT_N - 1) / 2.0
    np.minimum(idx, _LUT_N - 1, out=idx)
    bgr = _TONE_LUT[idx.astype(np.int32)][:, ::-1].reshape(h, w, 3)
    if channels == 1:
        return cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(bgr)


def _ground(
    world: World,
    u: np.ndarray,
    cam_c: np.ndarray,
    f_px: float,
    todo: np.ndarray,
    bg: np.ndarray,
    ground_depth: np.ndarray,
) -> np.ndarray:
    """Shade the ground into ``bg`` for the pixels ``todo`` that look down at it; returns them."""
    light = world.lighting
    if world.terrain.ground_d <= cam_c[2]:
        return np.zeros(0, dtype=np.int64)
    gsel = np.flatnonzero(todo & (u[:, 2] > 1e-6))
    uz = u[gsel, 2]
    tg = (world.terrain.ground_d - cam_c[2]) / uz
    near = tg < _MAX_GROUND_M
    horizon = light.horizon_rgb.astype(np.float32)[None]
    bg[gsel[~near]] = horizon
    gi, tg, uz = gsel[near], tg[near], uz[near]
    pts = cam_c[:2] + tg[:, None] * u[gi, :2]
    fp = (tg / f_px / np.sqrt(np.maximum(uz, 0.02))).astype(np.float32)
    if world.terrain.kind == "farmland":
        col = ground_rgb(pts, fp, world.terrain, light)
    else:
        col = GROUND_SHADERS[world.terrain.kind](pts, fp, u[gi], world.terrain, light)
    hz = haze_factor(tg, world.visibility_m)[:, None]
    bg[gi] = col * hz + horizon * (1 - hz)
    ground_depth[gi] = tg
    return gsel


def _cirrus(
    world: World,
    u: np.ndarray,
    cam_c: np.ndarray,
    f_px: float,
    sky: np.ndarray,
    t: float,
    bg: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Composite cirrus layers over the sky pixels ``sky``; returns their opacity and object."""
    npx = len(u)
    cir_alpha = np.zeros(npx, np.float32)
    cir_obj = np.full(npx, -1, dtype=np.int64)
    for layer in world.cirrus:
        if layer.layer_d >= cam_c[2]:
            continue  # the renderer only draws cirrus above the camera
        ci = sky[u[sky, 2] < -1e-4]
        tc = (layer.layer_d - cam_c[2]) / u[ci, 2]
        pts = cam_c[:2] + tc[:, None] * u[ci, :2] - world.wind_ned[:2] * t
        fp = (tc / f_px / np.sqrt(np.maximum(-u[ci, 2], 0.02))).astype(np.float32)
        a = cirrus_alpha(layer, pts, fp) * haze_factor(tc * 0.3, world.visibility_m)
        col = cirrus_rgb(world.lighting)
        bg[ci] = bg[ci] * (1 - a[:, None]) + col[None] * a[:, None]
        stronger = a > cir_alpha[ci]
        cir_obj[ci[stronger]] = layer.obj
        cir_alpha[ci] = 1 - (1 - cir_alpha[ci]) * (1 - a)
    return cir_alpha, cir_obj


def _cloud_colour(
    world: World,
    hits,
    ci: np.ndarray,
    u: np.ndarray,
    cam_c: np.ndarray,
    f_px: float,
    t: float,
    centers: np.ndarray,
    axes: np.ndarray,
):
    """Opacity (N,), hazed colour (N, 3) and object ids (N,) of the cloud pixels ``ci``."""
    light = world.lighting
    bid = hits.blob[ci]
    has = bid >= 0
    bsafe = np.maximum(bid, 0)
    depth = np.where(has, hits.depth[ci], np.linalg.norm(centers[bsafe] - cam_c, axis=1))
    uc = u[ci]
    p = cam_c + depth[:, None] * uc
    mats = blob_inverse_frames(axes, world.blobs.yaw)
    q = np.einsum("nij,nj->ni", mats[bsafe], p - centers[bsafe])
    nrm = np.einsum("nji,nj->ni", mats[bsafe], q)
    nrm = np.where(has[:, None], nrm, -uc)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    nrm = nrm.astype(np.float32)
    facing = np.abs(np.einsum("ij,ij->i", nrm, uc)).astype(np.float32)
    fp = (depth / f_px / np.maximum(facing, 0.25)).astype(np.float32)
    obj = world.blobs.obj[bsafe]
    # the texture moves with the wind: evaluate it in the clouds' own (t = 0) frame
    if world.motion is None:
        tex = world.texture(p - cam_c, fp, t=t, origin=cam_c - world.wind_ned * t)
        drift_d = world.wind_ned[2] * t
    else:
        # each cloud drifts on its own: shift each pixel by its cloud's drift relative to the
        # first cloud's (small, added in float64) and put that drift into the origin
        drift = world.drift(t)
        tex = world.texture(p - cam_c - (drift[obj] - drift[0]), fp, t=t, origin=cam_c - drift[0])
        drift_d = drift[obj, 2]
    lo = np.array([o.box_lo[2] for o in world.objects])[obj] + drift_d
    hi = np.array([o.box_hi[2] for o in world.objects])[obj] + drift_d
    rel_h = ((hi - p[:, 2]) / np.maximum(hi - lo, 1.0)).astype(np.float32)
    # the look shades the surface and makes thin parts patchy where the texture is low
    a, col = LOOKS[world.look](hits.tau[ci], nrm, rel_h, tex, uc.astype(np.float32), light)
    hz = haze_factor(depth, world.visibility_m)[:, None]
    col = col * hz + light.horizon_rgb.astype(np.float32)[None] * (1 - hz)
    return a, col, np.where(has & (a >= SURFACE_ALPHA), obj + 1, 0)


def render(
    world: World,
    camera: Camera,
    pose: Pose,
    t: float = 0.0,
    channels: int = 3,
    with_depth: bool = False,
) -> RenderResult:
    """Render one frame.

    Args:
        world: the scene.
        camera: intrinsics and distortion (the image is rendered distorted, like a real lens).
        pose: the true camera pose in the world's NED frame.
        t: time in seconds (wind drift and cloud evolution).
        channels: 3 for BGR, 1 for a single-channel (grayscale, infrared-like) image.
        with_depth: also return the depth image.
    """
    h, w = camera.height, camera.width
    npx = h * w
    # unit rays in NED; float32 is ample (1e-7 rad, 2 mm at 20 km) and halves memory traffic
    u = _camera_rays(camera) @ pose.R_nc.T.astype(np.float32)
    cam_c = np.asarray(pose.C, dtype=float)
    f_px = 0.5 * (camera.fx + camera.fy)

    # clouds first, so that nothing is shaded behind opaque cloud
    centers, axes = world.blob_state(t)
    hits = trace_blobs(
        camera, pose, u, centers, axes, world.blobs.yaw, world.blobs.density, world.blobs.lumps
    )
    # a look thins tau by MIN_TAU_SCALE at most: beyond that the background never shows
    hidden = hits.tau * MIN_TAU_SCALE > 9.0
    bg = np.zeros((npx, 3), np.float32)
    ground_depth = np.full(npx, np.inf)
    gsel = _ground(world, u, cam_c, f_px, ~hidden, bg, ground_depth)
    todo = ~hidden
    todo[gsel] = False
    sky = np.flatnonzero(todo)
    bg[sky] = sky_rgb(u[sky], world.lighting)
    cir_alpha, cir_obj = _cirrus(world, u, cam_c, f_px, sky, t, bg)

    alpha_cloud = np.zeros(npx, np.float32)
    inst = np.zeros(npx, np.int32)
    rgb = bg
    ci = np.flatnonzero(hits.tau > 1e-4)
    if len(ci):
        a, col, ids = _cloud_colour(world, hits, ci, u, cam_c, f_px, t, centers, axes)
        rgb[ci] = bg[ci] * (1 - a[:, None]) + col * a[:, None]
        alpha_cloud[ci] = a
        inst[ci] = ids
    total = 1.0 - (1.0 - alpha_cloud) * (1.0 - cir_alpha)
    mask = total >= CLOUD_ALPHA
    use_cir = mask & (cir_alpha > alpha_cloud) & (cir_obj >= 0)
    inst[use_cir] = cir_obj[use_cir] + 1
    inst[~mask] = 0
    out_depth = None
    if with_depth:
        if world.terrain.ground_d > cam_c[2]:  # hidden ground still has a depth
            down = np.flatnonzero(hidden & (u[:, 2] > 1e-6))
            ground_depth[down] = (world.terrain.ground_d - cam_c[2]) / u[down, 2]
        d = ground_depth.copy()
        cm = alpha_cloud >= CLOUD_ALPHA
        d[cm] = hits.depth[cm]
        out_depth = d.astype(np.float32).reshape(h, w)
    return RenderResult(
        image=_to_uint8(rgb, channels, h, w),
        mask=mask.reshape(h, w),
        instances=inst.reshape(h, w),
        alpha=total.astype(np.float32).reshape(h, w),
        depth=out_depth,
    )
