"""The synthetic flight scene shared by test_pipeline_flight_wind.py and _adjust.py (issue 12).

The scene is drawn here, not by skysense's renderer: each cloud is a flat grey disc (the
projection of a 1 km sphere, so its edge has no corners) carrying dark Gaussian dots, each the
image of one cloud point in a ±200 m slab. The dots are the features: their centres are exact
projections, so the tracks measure true points and the truth of every triangulated point is
known. The camera flies north at 128 m/s (250 kt) looking ahead, one frame per 201 m (every
frame is a sample frame at default.yaml's 200 m baseline); the clouds are 7.5–9 km ahead and
drift with the planted wind (cloud and dots move by ``w t``).

Not a test module: the tests load it by path (``_load_flight_scene`` in each), as the tests run
with ``--import-mode=importlib`` and a helper beside them is not importable by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from skysense.formats.clip_types import NavAccuracy
from skysense.geometry import Camera, GeoOrigin, Pose, ned_to_geodetic
from skysense.inference.config import PipelineConfig, load_pipeline_config
from skysense.inference.pipeline import Pipeline, Update

ORIGIN = GeoOrigin(47.95, 11.60, 1500.0)
CAM = Camera.from_fov(800, 600, 60.0, 45.0)
SPEED_MS = 128.0
STEP_M = 201.0  # just over default.yaml's 200 m baseline: every frame is a sample frame
DT_S = STEP_M / SPEED_MS
#: cloud centres (north, east, down) m and radius m: a 3 x 2 layout filling the frame
CLOUDS = (
    (7600.0, -2600.0, -1200.0, 1000.0),
    (8400.0, 0.0, -1300.0, 1000.0),
    (9000.0, 2600.0, -1100.0, 1000.0),
    (8800.0, -2500.0, 1100.0, 1000.0),
    (7800.0, 100.0, 1200.0, 1000.0),
    (8200.0, 2500.0, 1000.0, 1000.0),
)
DOT_SPACING_PX = 13.0
DOT_SIGMA_PX = 1.3


@dataclass
class Scene:
    """Cloud points (N, 3) NED at t = 0, drifting with ``wind``; the per-frame metadata noise."""

    points: np.ndarray
    cloud_of: np.ndarray
    shade: np.ndarray
    wind: np.ndarray
    yaw_noise: np.ndarray
    pitch_noise: np.ndarray
    _frames: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    @classmethod
    def build(
        cls,
        wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
        att_noise_deg: float = 0.0,
        seed: int = 0,
        frames: int = 64,
    ) -> Scene:
        rng = np.random.default_rng(seed)
        pose0 = true_pose(0.0)
        pts, owner = [], []
        for k, (n, e, d, r) in enumerate(CLOUDS):
            m = 1200
            rad = 0.85 * r * np.sqrt(rng.uniform(0, 1, m))
            ang = rng.uniform(0, 2 * np.pi, m)
            p = np.stack(
                [n + rng.uniform(-200, 200, m), e + rad * np.cos(ang), d + rad * np.sin(ang)], 1
            )
            pts.append(p)
            owner.append(np.full(m, k))
        cand, cand_of = np.concatenate(pts), np.concatenate(owner)
        # thin to one dot per DOT_SPACING_PX in the first frame (greedy, random order), so
        # that the detector's 7 px minimum distance and LK's window see separate dots
        uv, _ = pose0.project(CAM, cand)
        keep: list[int] = []
        grid: dict[tuple[int, int], list[int]] = {}
        cell = DOT_SPACING_PX
        for i in rng.permutation(len(cand)):
            gx, gy = int(uv[i, 0] // cell), int(uv[i, 1] // cell)
            near = [
                j
                for dx in (-1, 0, 1)
                for dy in (-1, 0, 1)
                for j in grid.get((gx + dx, gy + dy), [])
            ]
            if all(np.hypot(*(uv[i] - uv[j])) >= DOT_SPACING_PX for j in near):
                keep.append(i)
                grid.setdefault((gx, gy), []).append(i)
        idx = np.array(sorted(keep))
        return cls(
            points=cand[idx],
            cloud_of=cand_of[idx],
            shade=rng.uniform(60, 110, len(idx)),
            wind=np.asarray(wind_ned, float),
            yaw_noise=rng.normal(0, att_noise_deg, frames),
            pitch_noise=rng.normal(0, att_noise_deg, frames),
        )

    def points_at(self, t: float) -> np.ndarray:
        return self.points + self.wind * t

    def render(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame i (HxW uint8) and its cloud mask (HxW bool), drawn with the true pose."""
        if i not in self._frames:
            self._frames[i] = self._draw(i * DT_S)
        return self._frames[i]

    def _draw(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pose = true_pose(t)
        w, h = CAM.width, CAM.height
        sky = np.linspace(175.0, 120.0, h)[:, None].repeat(w, 1)
        base = sky.copy()
        mask = np.zeros((h, w), np.uint8)
        dots = np.zeros((h, w))
        pts = self.points_at(t)
        # far clouds first, so nearer ones cover them
        cen = np.array([c[:3] for c in CLOUDS]) + self.wind * t
        z = pose.to_camera(cen)[:, 2]
        for k in np.argsort(-z):
            (u, v), r_px = CAM.project(pose.to_camera(cen[k]))[0], CLOUDS[k][3] * CAM.fx / z[k]
            disc = np.zeros((h, w), np.uint8)
            cv2.circle(
                disc, (round(u * 16), round(v * 16)), round(r_px * 16), 255, -1, cv2.LINE_AA, 4
            )
            a = disc / 255.0
            base = base * (1 - a) + 215.0 * a
            mask = np.maximum(mask, disc)
            dots *= 1 - a  # a nearer cloud hides the farther one's dots
            sel = self.cloud_of == k
            duv, front = pose.project(CAM, pts[sel])
            add_dots(dots, duv[front], self.shade[sel][front])
        img = np.clip(base - dots, 0, 255).astype(np.uint8)
        return img, mask > 127

    def meta(self, i: int) -> dict[str, float]:
        """Frame i's meta.csv row: the true position, the attitude with the planted noise."""
        return meta_row(i, i * DT_S, self.yaw_noise[i], self.pitch_noise[i])


def meta_row(frame: int, t: float, yaw: float = 0.0, pitch: float = 0.0) -> dict[str, float]:
    """A meta.csv row at time t on the true track (attitude angles in degrees)."""
    lat, lon, alt = (float(v) for v in ned_to_geodetic(true_position(t), ORIGIN))
    return {
        "frame": frame,
        "t": t,
        "lat": lat,
        "lon": lon,
        "alt": alt,
        "roll": 0.0,
        "pitch": float(pitch),
        "yaw": float(yaw),
        "pan": 0.0,
        "tilt": 0.0,
        "gimbal_roll": 0.0,
    }


def true_position(t: float) -> np.ndarray:
    return np.array([SPEED_MS * t, 0.0, 0.0])


def true_pose(t: float) -> Pose:
    return Pose.from_attitude(true_position(t), 0.0, 0.0, 0.0)


def add_dots(acc: np.ndarray, uv: np.ndarray, amp: np.ndarray, half: int = 4) -> None:
    """Add Gaussian dots (sigma ``DOT_SIGMA_PX``) centred at sub-pixel ``uv`` into ``acc``."""
    h, w = acc.shape
    inside = (uv[:, 0] > -half) & (uv[:, 0] < w + half) & (uv[:, 1] > -half) & (uv[:, 1] < h + half)
    uv, amp = uv[inside], amp[inside]
    off = np.arange(-half, half + 1)
    xs = np.round(uv[:, 0]).astype(int)[:, None, None] + off[None, None, :]
    ys = np.round(uv[:, 1]).astype(int)[:, None, None] + off[None, :, None]
    xs, ys = np.broadcast_arrays(xs, ys)
    g = amp[:, None, None] * np.exp(
        -((xs - uv[:, 0, None, None]) ** 2 + (ys - uv[:, 1, None, None]) ** 2)
        / (2 * DOT_SIGMA_PX**2)
    )
    ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    np.add.at(acc, (ys[ok], xs[ok]), g[ok])


def flight_config(**overrides: object) -> PipelineConfig:
    return load_pipeline_config("default", dict(overrides))


def make_pipeline(cfg: PipelineConfig, nav_deg: float = 0.1) -> Pipeline:
    nav = NavAccuracy(position_m=0.5, attitude_deg=nav_deg)
    return Pipeline(cfg, None, CAM, origin=ORIGIN, rng=np.random.default_rng(0), nav_accuracy=nav)


def drive(pipe: Pipeline, scene: Scene, frames: int) -> list[Update]:
    out = []
    for i in range(frames):
        img, mask = scene.render(i)
        up = pipe.step(img, scene.meta(i), mask)
        assert up.is_sample, i
        out.append(up)
    return out


def median_error(scene: Scene, up: Update) -> float:
    """Median distance (m) of an update's points to the true cloud points they belong to.

    Each point is matched to the true point whose bearing from the true camera is nearest
    (the dots are >= 13 px apart, the triangulated points' bearings are within a pixel or so),
    so the figure is the error along the ray, i.e. the depth error.
    """
    if len(up.points) == 0:
        return math.nan
    t = up.t
    pose = true_pose(t)
    truth = scene.points_at(t)
    ray_t = truth - pose.C
    ray_t /= np.linalg.norm(ray_t, axis=1, keepdims=True)
    ray_p = up.points - pose.C
    ray_p /= np.linalg.norm(ray_p, axis=1, keepdims=True)
    j = np.argmax(ray_p @ ray_t.T, axis=1)
    return float(np.median(np.linalg.norm(up.points - truth[j], axis=1)))
