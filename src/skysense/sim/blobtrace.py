"""Ray casting of ellipsoid clusters: per-pixel optical depth, nearest surface and blob id.

For each blob, only the pixels of its projected bounding box are tested, with the analytic
ray–ellipsoid intersection (vectorised numpy). Blobs are taken front to back and pixels that
are already opaque in front of a blob are skipped, so a close cloud filling the view costs
about one pass over the image, not one pass per blob. Written by hand: this is the renderer's
core and no maintained library casts rays through ellipsoids on the CPU in numpy.

Opacity of one blob along a ray is ``coverage * (1 - exp(-density * chord))``: the chord
length makes edges soft where the cloud is thin, and ``coverage`` (signed distance to the
silhouette in pixels, clamped to [0, 1]) anti-aliases silhouettes that are sharper than a
pixel. Blobs combine by multiplying transmittances (optical depths add), which is order
independent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.sim.clouds import LUMP_AMP, blob_half_extents

#: optical depth beyond which a pixel counts as opaque (transmittance < 0.25 %)
OPAQUE_TAU = 6.0
#: a blob counts for the nearest surface (texture, normal, instance id) above this opacity
SURFACE_ALPHA = 0.02


@dataclass
class BlobHits:
    """Per-pixel results of casting rays through blobs, flat over H*W pixels.

    Attributes:
        tau: (P,) summed optical depth.
        depth: (P,) distance along the ray to the nearest significant blob surface (inf: none).
        blob: (P,) index of that blob (-1: none).
    """

    tau: np.ndarray
    depth: np.ndarray
    blob: np.ndarray


def blob_inverse_frames(axes: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(B, 3, 3) matrices W mapping NED offsets from a blob's centre into its unit sphere."""
    c, s = np.cos(yaw), np.sin(yaw)
    rt = np.zeros((len(yaw), 3, 3))
    # R = Rz(yaw); W = diag(1/axes) R^T
    rt[:, 0, 0], rt[:, 0, 1] = c, s
    rt[:, 1, 0], rt[:, 1, 1] = -s, c
    rt[:, 2, 2] = 1.0
    return rt / axes[:, :, None]


_SIGNS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
#: the 12 edges of a box as pairs of corner indices (corners differ in one sign)
_EDGES = np.array(
    [(a, b) for a in range(8) for b in range(a + 1, 8) if np.sum(_SIGNS[a] != _SIGNS[b]) == 1]
)
_NEAR_M = 1.0


def _frustum_culled(camera: Camera, pc: np.ndarray) -> np.ndarray:
    """(B,) True where all 8 camera-frame corners lie outside one plane of the view frustum."""
    slack = 1.15 if camera.has_distortion else 1.0
    w, h = camera.width, camera.height
    xmin = (-0.5 - camera.cx) / camera.fx * slack
    xmax = (w - 0.5 - camera.cx) / camera.fx * slack
    ymin = (-0.5 - camera.cy) / camera.fy * slack
    ymax = (h - 0.5 - camera.cy) / camera.fy * slack
    x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
    out = np.all(z < _NEAR_M, axis=1)
    for side in (x - xmin * z, xmax * z - x, y - ymin * z, ymax * z - y):
        out |= np.all(side < 0, axis=1)
    return out


def screen_boxes(camera: Camera, pose: Pose, centers: np.ndarray, ext: np.ndarray) -> np.ndarray:
    """Integer pixel boxes (B, 4) x0, y0, x1, y1 (exclusive) of each blob; x0 >= x1 when unseen.

    Boxes outside the view frustum are empty. A box that crosses the camera's near plane is
    clipped to it first (its vertices in front plus its edges' crossings), so a cloud just
    above the camera does not make every pixel test it.
    """
    w, h = camera.width, camera.height
    corners = centers[:, None, :] + _SIGNS[None] * ext[:, None, :]
    pc = pose.to_camera(corners)
    z = pc[..., 2]
    margin = 3.0 + (0.03 * max(w, h) if camera.has_distortion else 0.0)
    uv, _ = camera.project(pc)
    x0 = np.floor(uv[..., 0].min(axis=1) - margin)
    x1 = np.ceil(uv[..., 0].max(axis=1) + margin) + 1
    y0 = np.floor(uv[..., 1].min(axis=1) - margin)
    y1 = np.ceil(uv[..., 1].max(axis=1) + margin) + 1
    culled = _frustum_culled(camera, pc)
    partial = ~culled & np.any(z < _NEAR_M, axis=1)
    for b in np.flatnonzero(partial):
        if camera.has_distortion:  # the polynomial is meaningless far outside the image
            x0[b], y0[b], x1[b], y1[b] = 0, 0, w, h
            continue
        p = pc[b]
        za, zb = p[_EDGES[:, 0], 2], p[_EDGES[:, 1], 2]
        cross = (za - _NEAR_M) * (zb - _NEAR_M) < 0
        f = (_NEAR_M - za[cross]) / (zb[cross] - za[cross])
        e0, e1 = p[_EDGES[cross, 0]], p[_EDGES[cross, 1]]
        pts = np.concatenate([p[z[b] >= _NEAR_M], e0 + f[:, None] * (e1 - e0)])
        u = camera.fx * pts[:, 0] / pts[:, 2] + camera.cx
        v = camera.fy * pts[:, 1] / pts[:, 2] + camera.cy
        x0[b], x1[b] = np.floor(u.min() - margin), np.ceil(u.max() + margin) + 1
        y0[b], y1[b] = np.floor(v.min() - margin), np.ceil(v.max() + margin) + 1
    boxes = np.stack(
        [np.clip(x0, 0, w), np.clip(y0, 0, h), np.clip(x1, 0, w), np.clip(y1, 0, h)], axis=1
    ).astype(int)
    boxes[culled] = 0
    return boxes


def trace_blobs(
    camera: Camera,
    pose: Pose,
    rays: np.ndarray,
    centers: np.ndarray,
    axes: np.ndarray,
    yaw: np.ndarray,
    density: np.ndarray,
    lumps: np.ndarray,
) -> BlobHits:
    """Cast every pixel's ray through the blobs.

    Args:
        camera: the camera (for screen boxes and the pixel scale).
        pose: the camera pose (centre and orientation in NED).
        rays: (H*W, 3) unit rays in NED, row-major over the image.
        centers: (B, 3) the blobs' centres at this instant, NED metres (``clouds.Blobs``).
        axes: (B, 3) their semi-axes, metres.
        yaw: (B,) their rotation about the down axis, radians.
        density: (B,) their extinction coefficient, 1/m.
        lumps: (B, LUMP_WAVES, 4) their silhouette lumps (``clouds.Blobs``).

    Returns:
        BlobHits over the H*W pixels.
    """
    w = camera.width
    npx = camera.width * camera.height
    tau = np.zeros(npx)
    depth = np.full(npx, np.inf)
    blob = np.full(npx, -1, dtype=np.int64)
    opaque_at = np.full(npx, np.inf)  # depth from which the pixel is opaque
    if len(centers) == 0:
        return BlobHits(tau, depth, blob)
    ext = blob_half_extents(axes, yaw)
    boxes = screen_boxes(camera, pose, centers, ext)
    dist = np.linalg.norm(centers - pose.C, axis=1)
    near = dist - ext.max(axis=1)
    mats = blob_inverse_frames(axes, yaw)
    f_px = 0.5 * (camera.fx + camera.fy)
    r_mean = np.cbrt(axes.prod(axis=1))
    seen = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
    for b in np.flatnonzero(seen)[np.argsort(near[seen], kind="stable")]:
        x0, y0, x1, y1 = boxes[b]
        idx = (np.arange(y0, y1)[:, None] * w + np.arange(x0, x1)[None, :]).ravel()
        idx = idx[opaque_at[idx] > near[b]]
        if len(idx) == 0:
            continue
        m = mats[b]
        d = rays[idx] @ m.T
        o = m @ (pose.C - centers[b])
        a = np.einsum("ij,ij->i", d, d)
        bb = d @ o
        c0 = float(o @ o) - 1.0
        tc = -bb / a
        h2 = np.maximum(c0 + 1.0 + bb * tc, 0.0)
        # lumpy silhouette: the radius varies with the closest-approach point on the sphere
        q = o[None, :] + tc[:, None] * d
        lump = LUMP_AMP * np.sin(q @ lumps[b, :, :3].T + lumps[b, :, 3]).sum(axis=1)
        r_px = f_px * r_mean[b] / max(dist[b], 1.0)
        cover = np.clip(0.5 + (1.0 + lump - np.sqrt(h2)) * r_px, 0.0, 1.0)
        sq = np.sqrt(np.maximum(bb * bb - a * c0, 0.0))
        t_far = (-bb + sq) / a
        keep = (cover > 0.0) & (t_far > 0.0)
        if not keep.any():
            continue
        idx, a, bb, sq, t_far, cover = (
            idx[keep],
            a[keep],
            bb[keep],
            sq[keep],
            t_far[keep],
            cover[keep],
        )
        t_near = np.maximum((-bb - sq) / a, 0.0)
        chord = t_far - t_near
        chord_aa = 2.0 * r_mean[b] * min(np.sqrt(2.0 / max(r_px, 1e-6)), 1.0)
        alpha = cover * -np.expm1(-density[b] * np.maximum(chord, chord_aa))
        tau[idx] -= np.log1p(-np.minimum(alpha, 0.9999))
        closer = (alpha > SURFACE_ALPHA) & (t_near < depth[idx])
        ci = idx[closer]
        depth[ci] = t_near[closer]
        blob[ci] = b
        newly = tau[idx] >= OPAQUE_TAU
        oi = idx[newly]
        opaque_at[oi] = np.minimum(opaque_at[oi], depth[oi])
    return BlobHits(tau, depth, blob)
