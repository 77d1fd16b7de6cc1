"""Tiny clips for the campaign tests: world-fixed discs in two truth boxes, a moving camera.

Like tests/inference/test_pipeline_synthetic.py's scene (not skysense's renderer, which
nothing here depends on), at 160x120 and 2 fps so a run takes about a second.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.formats import ClipInfo, TruthCloud, meta_csv_text, write_clip_header
from skysense.geometry import Camera, GeoOrigin, Pose, ned_to_geodetic

ORIGIN = GeoOrigin(47.95, 11.60, 1500.0)
CLOUDS = (
    TruthCloud("big", (5000.0, -700.0, -200.0), (2000.0, 2000.0, 1000.0)),
    TruthCloud("small", (6500.0, 1200.0, 100.0), (1000.0, 1000.0, 1300.0)),
)


def make_clip(root: Path, seed: int = 0, frames: int = 16, size=(160, 120), fps: float = 2.0,
              speed_ms: float = 128.6) -> Path:
    """Write a clip folder (clip.yaml, frames/, masks/, meta.csv, truth.yaml)."""
    rng = np.random.default_rng(seed)
    cam = Camera.from_fov(size[0], size[1], 60.0, 45.0)
    puffs = []
    for c in CLOUDS:
        lo, hi = np.asarray(c.lo), np.asarray(c.hi)
        n = 400
        radius = rng.uniform(60, 140, n)
        centre = lo + rng.uniform(0, 1, (n, 3)) * (hi - lo)
        centre = np.clip(centre, lo + radius[:, None], hi - radius[:, None])
        shade = rng.uniform(150, 255, n)
        puffs.append(np.column_stack([centre, radius, shade]))
    p = np.concatenate(puffs)
    (root / "frames").mkdir(parents=True, exist_ok=True)
    (root / "masks").mkdir(exist_ok=True)
    sky = np.linspace(170, 90, size[1])[:, None].repeat(size[0], 1).astype(np.uint8)
    rows = []
    for i in range(frames):
        t = i / fps
        pos = np.array([speed_ms * t, 20.0 * seed, 0.0])
        pose = Pose.from_attitude(pos, 0.0, 0.0, 0.0, tilt=3.0)
        img, mask = cv2.merge([sky, sky, sky]), np.zeros(size[::-1], np.uint8)
        cam_pts = pose.to_camera(p[:, :3])
        uv, front = cam.project(cam_pts)
        r_px = p[:, 3] * cam.fx / np.maximum(cam_pts[:, 2], 1.0)
        for j in np.argsort(-cam_pts[:, 2]):
            if front[j] and r_px[j] >= 0.7:
                ctr, rad = (round(uv[j, 0] * 16), round(uv[j, 1] * 16)), round(r_px[j] * 16)
                v = int(p[j, 4])
                cv2.circle(img, ctr, rad, (v, v, v), -1, cv2.LINE_AA, 4)
                cv2.circle(mask, ctr, rad, 255, -1, cv2.LINE_8, 4)
        cv2.imwrite(str(root / "frames" / f"{i:06d}.png"), img)
        cv2.imwrite(str(root / "masks" / f"{i:06d}.png"), mask)
        lat, lon, alt = (float(v) for v in ned_to_geodetic(pos, ORIGIN))
        rows.append({"frame": i, "t": t, "lat": lat, "lon": lon, "alt": alt, "roll": 0.0,
                     "pitch": 0.0, "yaw": 0.0, "pan": 0.0, "tilt": 3.0, "gimbal_roll": 0.0})
    write_clip_header(root, ClipInfo(fps=fps, camera=cam, origin=ORIGIN), list(CLOUDS))
    (root / "meta.csv").write_text(meta_csv_text(rows))
    return root


@pytest.fixture(scope="session")
def four_clips(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with four short clips, flight0..flight3."""
    root = tmp_path_factory.mktemp("flights")
    for k in range(4):
        make_clip(root / f"flight{k}", seed=k)
    return root


@pytest.fixture(scope="module")
def cluster_address():
    """A 2-worker local Dask cluster on loopback, for the tests that need its address."""
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address
