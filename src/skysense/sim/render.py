"""The renderer: one pure function from (world, camera, pose, time) to image, mask and ids.

The cloud mask is exact by construction: a pixel is cloud when the clouds' opacity along its
ray, ``1 - transmittance`` before haze, is at least ``CLOUD_ALPHA`` (0.5). Haze dims distant
clouds in the image but does not change the mask (the dataset sampler keeps clouds within the
visibility, so labelled clouds are visible).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.sim.blobtrace import SURFACE_ALPHA, blob_inverse_frames, trace_blobs
from skysense.sim.shading import (
    cirrus_alpha,
    cirrus_rgb,
    cloud_rgb,
    ground_rgb,
    haze_factor,
    sky_rgb,
)
from skysense.sim.world import World

#: a pixel is "cloud" in the mask when the cloud opacity along its ray is at least this
CLOUD_ALPHA = 0.5
#: how far the ground is drawn before it is all haze, metres
_MAX_GROUND_M = 400_000.0
#: exposure of the tone curve ``1 - exp(-EXPOSURE * x)``
EXPOSURE = 1.6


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


def _to_uint8(rgb: np.ndarray, channels: int, h: int, w: int) -> np.ndarray:
    """Linear RGB (P, 3) to gamma-encoded 8-bit BGR (H, W, 3) or gray (H, W)."""
    # a soft shoulder instead of clipping keeps texture in bright cloud tops, then gamma
    x = (-np.expm1(-EXPOSURE * np.maximum(rgb, 0.0))) ** (1.0 / 2.2)
    if channels == 1:
        gray = x @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
        return (gray * 255.0 + 0.5).astype(np.uint8).reshape(h, w)
    return (x[:, ::-1] * 255.0 + 0.5).astype(np.uint8).reshape(h, w, 3)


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
    light = world.lighting
    cam_c = np.asarray(pose.C, dtype=float)
    f_px = 0.5 * (camera.fx + camera.fy)

    # --- background: sky, ground, cirrus -------------------------------------------------
    bg = np.empty((npx, 3), np.float32)
    uz = u[:, 2]
    ground_depth = np.full(npx, np.inf)
    gsel = uz > 1e-6 if world.terrain.ground_d > cam_c[2] else np.zeros(npx, bool)
    sky = ~gsel
    bg[sky] = sky_rgb(u[sky], light)
    if gsel.any():
        tg = (world.terrain.ground_d - cam_c[2]) / uz[gsel]
        near_ground = tg < _MAX_GROUND_M
        gi = np.flatnonzero(gsel)[near_ground]
        tg = tg[near_ground]
        pts = cam_c[:2] + tg[:, None] * u[gi, :2]
        fp = (tg / f_px / np.sqrt(np.maximum(uz[gi], 0.02))).astype(np.float32)
        col = ground_rgb(pts, fp, world.terrain, light)
        hz = haze_factor(tg, world.visibility_m)[:, None]
        horizon = light.horizon_rgb.astype(np.float32)[None]
        far = np.flatnonzero(gsel)[~near_ground]
        bg[far] = horizon
        bg[gi] = col * hz + horizon * (1 - hz)
        ground_depth[gi] = tg
    cir_alpha = np.zeros(npx, np.float32)
    cir_obj = np.full(npx, -1, dtype=np.int64)
    for layer in world.cirrus:
        if layer.layer_d >= cam_c[2]:
            continue  # the renderer only draws cirrus above the camera
        ci = np.flatnonzero(sky & (uz < -1e-4))
        tc = (layer.layer_d - cam_c[2]) / uz[ci]
        pts = cam_c[:2] + tc[:, None] * u[ci, :2] - world.wind_ned[:2] * t
        fp = (tc / f_px / np.sqrt(np.maximum(-uz[ci], 0.02))).astype(np.float32)
        a = cirrus_alpha(layer, pts, fp) * haze_factor(tc * 0.3, world.visibility_m)
        col = cirrus_rgb(light)
        bg[ci] = bg[ci] * (1 - a[:, None]) + col[None] * a[:, None]
        stronger = a > cir_alpha[ci]
        cir_obj[ci[stronger]] = layer.obj
        cir_alpha[ci] = 1 - (1 - cir_alpha[ci]) * (1 - a)

    # --- cumulus and stratocumulus blobs --------------------------------------------------
    centers, axes = world.blob_state(t)
    hits = trace_blobs(
        camera, pose, u, centers, axes, world.blobs.yaw, world.blobs.density, world.blobs.lumps
    )
    alpha_cloud = np.zeros(npx, np.float32)
    inst = np.zeros(npx, np.int32)
    rgb = bg
    ci = np.flatnonzero(hits.tau > 1e-4)
    if len(ci):
        bid = hits.blob[ci]
        has = bid >= 0
        depth = np.where(
            has, hits.depth[ci], np.linalg.norm(centers[np.maximum(bid, 0)] - cam_c, axis=1)
        )
        uc = u[ci]
        p = cam_c + depth[:, None] * uc
        mats = blob_inverse_frames(axes, world.blobs.yaw)
        bsafe = np.maximum(bid, 0)
        q = np.einsum("nij,nj->ni", mats[bsafe], p - centers[bsafe])
        nrm = np.einsum("nji,nj->ni", mats[bsafe], q)
        nrm = np.where(has[:, None], nrm, -uc)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        nrm = nrm.astype(np.float32)
        facing = np.abs(np.einsum("ij,ij->i", nrm, uc)).astype(np.float32)
        fp = (depth / f_px / np.maximum(facing, 0.25)).astype(np.float32)
        tex = world.texture(p - cam_c, fp, t=t, origin=cam_c - world.wind_ned * t)
        obj = world.blobs.obj[bsafe]
        lo = np.array([o.box_lo[2] for o in world.objects])[obj] + world.wind_ned[2] * t
        hi = np.array([o.box_hi[2] for o in world.objects])[obj] + world.wind_ned[2] * t
        rel_h = ((hi - p[:, 2]) / np.maximum(hi - lo, 1.0)).astype(np.float32)
        tau = hits.tau[ci] * np.exp(0.7 * np.clip(tex, -2.5, 2.5))
        a = (-np.expm1(-tau)).astype(np.float32)
        col = cloud_rgb(nrm, rel_h, tex, uc.astype(np.float32), light)
        hz = haze_factor(depth, world.visibility_m)[:, None]
        col = col * hz + light.horizon_rgb.astype(np.float32)[None] * (1 - hz)
        rgb[ci] = bg[ci] * (1 - a[:, None]) + col * a[:, None]
        alpha_cloud[ci] = a
        inst[ci] = np.where(has & (a >= SURFACE_ALPHA), obj + 1, 0)
    total = 1.0 - (1.0 - alpha_cloud) * (1.0 - cir_alpha)
    mask = total >= CLOUD_ALPHA
    use_cir = mask & (cir_alpha > alpha_cloud) & (cir_obj >= 0)
    inst[use_cir] = cir_obj[use_cir] + 1
    inst[~mask] = 0
    out_depth = None
    if with_depth:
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
