"""A synthetic clip that is not skysense's renderer: world-fixed heaps of bright discs.

Nothing in the pipeline may depend on how ``skysense sim`` draws clouds, so several test files
run it on this scene: clouds are heaps of discs fixed in the world, inside known truth boxes,
drawn far to near over a sky gradient; masks are the discs' union. Registered by this folder's
conftest, so tests write ``from synthetic_clip import make_clip``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from skysense.formats import ClipInfo, TruthCloud, meta_csv_text, write_clip_header
from skysense.geometry import Camera, GeoOrigin, Pose, ned_to_geodetic

ORIGIN = GeoOrigin(47.95, 11.60, 1500.0)
CLOUDS = (
    TruthCloud("big", (9000.0, -900.0, -200.0), (2000.0, 2000.0, 1000.0)),
    TruthCloud("small", (11500.0, 1400.0, 100.0), (1000.0, 1000.0, 1300.0)),
)


def make_clip(
    root: Path,
    frames: int = 60,
    speed_ms: float = 128.6,
    fps: float = 10.0,
    size=(800, 600),
    clouds=CLOUDS,
    seed: int = 0,
    masks: bool = True,
    truth: bool = True,
) -> Path:
    """Write a clip in DESIGN.md's format: frames, masks, meta.csv, clip.yaml, truth.yaml."""
    rng = np.random.default_rng(seed)
    cam = Camera.from_fov(size[0], size[1], 60.0, 45.0)
    puffs = []
    for c in clouds:
        lo, hi = np.asarray(c.lo), np.asarray(c.hi)
        n = int(2500 * np.prod(np.asarray(c.size_ned)) / 4e9) + 300
        centre = lo + rng.uniform(0, 1, (n, 3)) * (hi - lo)
        radius = rng.uniform(40, 110, n)
        # keep every disc inside its box so the truth holds the whole cloud
        centre = np.clip(centre, lo + radius[:, None], hi - radius[:, None])
        shade = rng.uniform(150, 255, n)
        puffs.append(np.concatenate([centre, radius[:, None], shade[:, None]], axis=1))
    puffs_a = np.concatenate(puffs) if puffs else np.zeros((0, 5))
    (root / "frames").mkdir(parents=True, exist_ok=True)
    if masks:
        (root / "masks").mkdir(exist_ok=True)
    rows = []
    sky = np.linspace(170, 90, size[1])[:, None].repeat(size[0], 1).astype(np.uint8)
    for i in range(frames):
        t = i / fps
        pos = np.array([speed_ms * t, 0.0, 0.0])
        pose = Pose.from_attitude(pos, 0.0, 0.0, 0.0, tilt=3.0)
        img = cv2.merge([sky, sky, sky])
        mask = np.zeros(size[::-1], np.uint8)
        if len(puffs_a):
            cam_pts = pose.to_camera(puffs_a[:, :3])
            uv, front = cam.project(cam_pts)
            r_px = puffs_a[:, 3] * cam.fx / np.maximum(cam_pts[:, 2], 1.0)
            order = np.argsort(-cam_pts[:, 2])
            for j in order:
                if not front[j] or r_px[j] < 0.7:
                    continue
                x, y = uv[j]
                if x < -r_px[j] or x > size[0] + r_px[j] or y < -r_px[j] or y > size[1] + r_px[j]:
                    continue
                ctr = (round(x * 16), round(y * 16))
                rad = round(r_px[j] * 16)
                v = int(puffs_a[j, 4])
                cv2.circle(img, ctr, rad, (v, v, v), -1, cv2.LINE_AA, 4)
                cv2.circle(mask, ctr, rad, 255, -1, cv2.LINE_8, 4)
        cv2.imwrite(str(root / "frames" / f"{i:06d}.png"), img)
        if masks:
            cv2.imwrite(str(root / "masks" / f"{i:06d}.png"), mask)
        lat, lon, alt = (float(v) for v in ned_to_geodetic(pos, ORIGIN))
        rows.append(
            {
                "frame": i,
                "t": t,
                "lat": lat,
                "lon": lon,
                "alt": alt,
                "roll": 0.0,
                "pitch": 0.0,
                "yaw": 0.0,
                "pan": 0.0,
                "tilt": 3.0,
                "gimbal_roll": 0.0,
            }
        )
    info = ClipInfo(fps=fps, camera=cam, origin=ORIGIN)
    write_clip_header(root, info, list(clouds) if truth else None)
    (root / "meta.csv").write_text(meta_csv_text(rows))
    return root
