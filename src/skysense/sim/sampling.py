"""Building worlds: random ones for still datasets (``sample_world``) and scenario ones for clips.

All randomness is drawn here, from the generator passed in; rendering adds none.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from skysense.geometry import Camera, Pose
from skysense.sim.clouds import Blobs, blobs_box, cumulus_blobs, stratocumulus_cell
from skysense.sim.noise import WaveNoise
from skysense.sim.scenario import Scenario, scenario_duration_bound
from skysense.sim.wind import CloudMotion, gust_series, shear_velocities
from skysense.sim.world import (
    CirrusLayer,
    CloudObject,
    World,
    cloud_texture,
    make_lighting,
    make_terrain,
)


@dataclass(frozen=True)
class WorldConfig:
    """Ranges random worlds are drawn from (``*_range`` = uniform or log-uniform interval)."""

    n_cumulus_range: tuple[int, int] = (0, 9)
    cumulus_width_range_m: tuple[float, float] = (300.0, 4000.0)
    distance_range_m: tuple[float, float] = (700.0, 25000.0)
    p_stratocumulus: float = 0.3
    p_cirrus: float = 0.35
    visibility_range_m: tuple[float, float] = (15000.0, 120000.0)
    sun_elevation_range_deg: tuple[float, float] = (-3.0, 70.0)
    p_snow: float = 0.15


@dataclass(frozen=True)
class View:
    """Where the camera of a still will be, so that clouds can be placed in its view."""

    camera: Camera
    pose: Pose
    ground_d: float


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _view_ray(rng: np.random.Generator, view: View, margin: float = 0.1) -> np.ndarray:
    """A unit NED ray through a random pixel of the view (a little beyond its edges)."""
    cam = view.camera
    u = rng.uniform(-margin, 1 + margin) * cam.width
    v = rng.uniform(-margin, 1 + margin) * cam.height
    return view.pose.rays_ned(cam, np.array([[u, v]]))[0]


def _random_cumulus(rng: np.random.Generator, cfg: WorldConfig, view: View, vis: float, obj: int):
    width = _log_uniform(rng, *cfg.cumulus_width_range_m)
    height = float(np.clip(width * rng.uniform(0.35, 1.3), 250.0, 4500.0))
    size = np.array([width * rng.uniform(0.75, 1.25), width * rng.uniform(0.75, 1.25), height])
    d_hi = min(cfg.distance_range_m[1], 0.75 * vis)
    dist = _log_uniform(rng, cfg.distance_range_m[0], max(d_hi, cfg.distance_range_m[0] * 1.01))
    dist = max(dist, 0.8 * float(np.linalg.norm(size)))
    center = view.pose.C + dist * _view_ray(rng, view)
    center[2] = min(center[2], view.ground_d - 150.0 - height / 2)  # base above the ground
    return cumulus_blobs(rng, center, size, obj, density=rng.uniform(0.015, 0.05), max_blobs=28)


def _stratocumulus(rng: np.random.Generator, view: View, vis: float, first_obj: int) -> list[Blobs]:
    cam_d = float(view.pose.C[2])
    agl = view.ground_d - cam_d
    layer_agl = rng.uniform(400.0, 3500.0)
    layer_d = view.ground_d - layer_agl
    thickness = rng.uniform(150.0, 500.0)
    if abs(layer_d - cam_d) < thickness:
        layer_d = cam_d + (thickness if layer_agl < agl else -thickness) * 1.5
    cells = []
    for _ in range(int(rng.integers(15, 50))):
        ray = _view_ray(rng, view, margin=0.15)
        if abs(ray[2]) < 1e-3 or np.sign(ray[2]) != np.sign(layer_d - cam_d):
            continue
        tt = (layer_d - cam_d) / ray[2]
        if not 300.0 < tt < min(25000.0, 0.75 * vis):
            continue
        width = rng.uniform(400.0, 1500.0)
        center = view.pose.C + tt * ray
        cells.append(
            stratocumulus_cell(
                rng,
                center,
                width,
                thickness,
                first_obj + len(cells),
                density=rng.uniform(0.01, 0.03),
            )
        )
    return cells


def _cirrus(rng: np.random.Generator, view: View, obj: int) -> CirrusLayer | None:
    layer_d = view.ground_d - rng.uniform(6000.0, 11000.0)
    if layer_d >= view.pose.C[2] - 500:
        return None
    noise = WaveNoise.sample(
        rng, (60.0, 6000.0), n_waves=20, dims=2, roughness=0.7, stretch=(1.0, 6.0)
    )
    th = rng.uniform(0, np.pi)
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    noise = dataclasses.replace(noise, wavevectors=noise.wavevectors @ rot.T)
    return CirrusLayer(
        float(layer_d), float(rng.uniform(0.3, 0.85)), float(rng.uniform(-0.6, 0.9)), noise, obj
    )


def sample_world(rng: np.random.Generator, cfg: WorldConfig, view: View) -> World:
    """A random world with clouds placed in (and around) the given view.

    Args:
        rng: all randomness comes from it.
        cfg: the ranges to draw from.
        view: the camera that will look at the world (clouds are placed in its view).
    """
    vis = _log_uniform(rng, *cfg.visibility_range_m)
    parts: list[Blobs] = []
    objects: list[CloudObject] = []
    for _ in range(int(rng.integers(cfg.n_cumulus_range[0], cfg.n_cumulus_range[1] + 1))):
        b = _random_cumulus(rng, cfg, view, vis, len(objects))
        if len(b):
            lo, hi = blobs_box(b)
            objects.append(CloudObject(f"cumulus{len(objects)}", "cumulus", tuple(lo), tuple(hi)))
            parts.append(b)
    if rng.uniform() < cfg.p_stratocumulus:
        for b in _stratocumulus(rng, view, vis, len(objects)):
            lo, hi = blobs_box(b)
            objects.append(
                CloudObject(f"stratocumulus{len(objects)}", "stratocumulus", tuple(lo), tuple(hi))
            )
            parts.append(b)
    cirrus = []
    if rng.uniform() < cfg.p_cirrus:
        layer = _cirrus(rng, view, len(objects))
        if layer is not None:
            c = view.pose.C
            objects.append(
                CloudObject(
                    "cirrus",
                    "cirrus",
                    (c[0] - 3e4, c[1] - 3e4, layer.layer_d - 50),
                    (c[0] + 3e4, c[1] + 3e4, layer.layer_d + 50),
                )
            )
            cirrus.append(layer)
    snow = rng.uniform(0.2, 0.8) if rng.uniform() < cfg.p_snow else 0.0
    terrain = make_terrain(
        rng,
        view.ground_d,
        water=rng.uniform(0.02, 0.25),
        town=rng.uniform(0.02, 0.2),
        forest=rng.uniform(0.1, 0.5),
        snow=snow,
    )
    lighting = make_lighting(rng.uniform(*cfg.sun_elevation_range_deg), rng.uniform(0, 360))
    return World(
        Blobs.concat(parts),
        tuple(objects),
        tuple(cirrus),
        lighting,
        terrain,
        vis,
        cloud_texture(rng),
    )


def scenario_world(s: Scenario) -> World:
    """The world of a clip scenario: its clouds inside their truth boxes, seeded by ``s.seed``."""
    rng = np.random.default_rng([s.seed, 7])
    centers = s.box_centers()
    parts, objects = [], []
    for i, (c, ctr) in enumerate(zip(s.clouds, centers, strict=True)):
        size = np.asarray(c.size_m, dtype=float)
        parts.append(cumulus_blobs(rng, ctr, size, i, density=c.density))
        objects.append(CloudObject(c.name, c.kind, tuple(ctr - size / 2), tuple(ctr + size / 2)))
    terrain = make_terrain(rng, s.origin.alt - s.ground_alt_m)
    lighting = make_lighting(s.sun_elevation_deg, s.heading_deg + s.sun_azimuth_deg)
    texture = cloud_texture(rng, drift_rate=0.3 * s.evolution)
    return World(
        Blobs.concat(parts),
        tuple(objects),
        (),
        lighting,
        terrain,
        s.visibility_m,
        texture,
        wind_ned=np.asarray(s.wind_ned_ms, dtype=float),
        evolution=s.evolution,
        motion=scenario_cloud_motion(s, centers),
    )


#: gust samples per correlation time (the gust is held between samples)
GUST_SAMPLES_PER_TAU = 20


def scenario_cloud_motion(s: Scenario, centers: np.ndarray) -> CloudMotion | None:
    """Each cloud's own drift (wind shear at its box centre, common gusts), seeded by
    ``s.seed``; None when neither is on (all clouds drift with ``wind_ned_ms``).

    Args:
        s: the scenario.
        centers: (C, 3) truth box centres at t = 0, NED m.
    """
    if not s.cloud_motion_on:
        return None
    vel = shear_velocities(centers, np.asarray(s.wind_ned_ms), np.asarray(s.wind_shear_ms_per_km))
    g = s.gusts
    if g.sigma_ms > 0:
        # a whole number of gust samples per frame, so that frames fall on samples
        per_frame = min(int(np.ceil((1.0 / s.fps) / (g.tau_s / GUST_SAMPLES_PER_TAU))), 1000)
        step = 1.0 / s.fps / per_frame
        t_end = scenario_duration_bound(s) + 1.0 / s.fps
        gt, gv = gust_series(np.random.default_rng([s.seed, 19]), t_end, step, g.sigma_ms, g.tau_s)
    else:
        gt, gv = np.zeros(0), np.zeros((0, 2))
    return CloudMotion(vel, gt, gv)


def random_view_pose(rng: np.random.Generator, camera: Camera) -> tuple[Pose, float, dict]:
    """A random airborne camera pose for a still: altitude, heading, pitch, roll, gimbal.

    Returns the pose (at the NED origin), the ground's down coordinate and the angles.
    """
    alt_agl = _log_uniform(rng, 300.0, 5000.0)
    angles = {
        "roll": float(rng.uniform(-12, 12)),
        "pitch": float(rng.uniform(-8, 10)),
        "yaw": float(rng.uniform(0, 360)),
        "pan": float(rng.uniform(-30, 30)),
        "tilt": float(rng.uniform(-15, 20)),
        "gimbal_roll": 0.0,
    }
    pose = Pose.from_attitude(np.zeros(3), **angles)
    return pose, alt_agl, angles


__all__ = ["View", "WorldConfig", "random_view_pose", "sample_world", "scenario_world"]
