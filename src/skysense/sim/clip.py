"""Rendering a scenario into a clip folder (DESIGN.md "Clips").

The clip holds exactly the format's files: clip.yaml, frames/, masks/ (0/255 cloud masks),
meta.csv and truth.yaml. The images are rendered with the true pose and camera; meta.csv holds
the pose as an INS would report it (the scenario's INS noise and errors, time offset and
jitter applied) and clip.yaml the camera as calibrated (``calibration_error``) and the INS's
stated ``nav_accuracy``. clip.yaml's extra keys: ``wind_ned`` (m/s; truth.yaml is at t = 0, a
box at time t is shifted by ``wind_ned * t``), ``truth_motion`` (with wind shear or gusts:
truth_motion.csv, each box's own offset and velocity at every frame time) and ``sim``
(scenario name, seed, speed, frame count, knobs, the true camera) for provenance.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skysense.core.config import to_plain
from skysense.core.files import staged_folder
from skysense.datasets.writers import write_image
from skysense.formats.clip import (
    ClipInfo,
    NavAccuracy,
    TruthCloud,
    meta_csv_text,
    write_clip_header,
    write_text_atomic,
)
from skysense.geometry import Camera, GeoOrigin, ned_to_geodetic
from skysense.metrics.truth import TRUTH_MOTION_COLUMNS
from skysense.sim.blobtrace import screen_boxes
from skysense.sim.clouds import blob_half_extents
from skysense.sim.ins_errors import ins_error_series
from skysense.sim.parallel import Progress, parallel_map
from skysense.sim.render import render
from skysense.sim.sampling import scenario_world
from skysense.sim.scenario import Scenario, scenario_frame_times
from skysense.sim.world import World

#: the clip file of each truth box's own motion (written with wind shear or gusts)
TRUTH_MOTION_FILE = "truth_motion.csv"


@dataclass(frozen=True)
class ClipSummary:
    """What was written: the folder, the frame count and the per-frame cloud pixel counts."""

    root: Path
    frames: int
    duration_s: float
    cloud_pixels: tuple[int, ...]


def any_cloud_in_view(world: World, scenario: Scenario, t: float) -> bool:
    """Whether any blob's projected bounding box overlaps the image at time t."""
    if len(world.blobs) == 0:
        return False
    centers, axes = world.blob_state(t)
    boxes = screen_boxes(
        scenario.camera(), scenario.pose(t), centers, blob_half_extents(axes, world.blobs.yaw)
    )
    return bool(np.any((boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])))


def meta_rows(s: Scenario, times: np.ndarray) -> list[dict[str, float]]:
    """meta.csv rows: the pose at ``t + time_offset_s + jitter`` with INS noise and errors.

    Each of ``ins_noise`` (white), ``ins_errors`` (bias, random walk, white) and
    ``time_jitter_s`` draws from its own seeded stream, so switching one on leaves the others'
    draws, and a clip without them, as they were.
    """
    rng = np.random.default_rng([s.seed, 11])
    origin = GeoOrigin(s.origin.lat, s.origin.lon, s.origin.alt)
    times = np.asarray(times, dtype=float)
    jitter = (
        np.random.default_rng([s.seed, 12]).normal(0.0, s.time_jitter_s, len(times))
        if s.time_jitter_s > 0
        else None
    )
    errors = (
        ins_error_series(times, s.ins_errors, np.random.default_rng([s.seed, 13]))
        if s.ins_errors.any
        else None
    )
    rows = []
    for i, t in enumerate(times):
        stamp = t + s.time_offset_s
        when = stamp if jitter is None else stamp + jitter[i]
        pos, ang = s.position(when), s.attitude_deg(when)
        if s.ins_noise.position_m > 0:
            pos = pos + rng.normal(0.0, s.ins_noise.position_m, 3)
        if s.ins_noise.attitude_deg > 0:
            ang = ang + rng.normal(0.0, s.ins_noise.attitude_deg, 3)
        if errors is not None:
            pos, ang = pos + errors[0][i], ang + errors[1][i]
        lat, lon, alt = ned_to_geodetic(pos, origin)
        rows.append(
            {
                "frame": i,
                "t": float(t),
                "lat": float(lat),
                "lon": float(lon),
                "alt": float(alt),
                "roll": float(ang[0]),
                "pitch": float(ang[1]),
                "yaw": float(ang[2] % 360.0),
                "pan": s.pan_deg(when),  # the gimbal's encoders: no INS error
                "tilt": float(s.gimbal_tilt_deg),
                "gimbal_roll": 0.0,
            }
        )
    return rows


# --- worker side: each process builds the world once from the scenario ------------------
_STATE: dict = {}


def _init_worker(s: Scenario, tmp: str) -> None:
    _STATE.update(scenario=s, world=scenario_world(s), camera=s.camera(), tmp=Path(tmp))


def _render_frame(job: tuple[int, float]) -> int:
    i, t = job
    s: Scenario = _STATE["scenario"]
    r = render(_STATE["world"], _STATE["camera"], s.pose(t), t, channels=s.channels)
    tmp: Path = _STATE["tmp"]
    write_image(tmp / "frames" / f"{i:06d}.{s.image_format}", r.image)
    write_image(tmp / "masks" / f"{i:06d}.png", r.mask.astype(np.uint8) * 255)
    return int(r.mask.sum())


def stated_nav_accuracy(s: Scenario) -> NavAccuracy:
    """clip.yaml's ``nav_accuracy``: the root-sum-square of the scenario's error magnitudes
    (bias, white noise incl. ``ins_noise``, the random walk over 10 s); the format's default
    for a quantity whose errors are all zero."""
    pos, att = s.ins_errors.stated_accuracy()
    pos = float(np.hypot(pos, s.ins_noise.position_m))
    att = float(np.hypot(att, s.ins_noise.attitude_deg))
    default = NavAccuracy()
    return NavAccuracy(
        pos if pos > 0 else default.position_m, att if att > 0 else default.attitude_deg
    )


def truth_motion_text(world: World, times: np.ndarray) -> str:
    """truth_motion.csv: every truth box's offset and drift velocity at each frame time."""
    lines = [",".join(TRUTH_MOTION_COLUMNS)]
    for t in np.asarray(times, dtype=float):
        off, vel = world.drift(float(t)), world.drift_velocity(float(t))
        for o, d, v in zip(world.objects, off, vel, strict=True):
            vals = ",".join(repr(float(x)) for x in (*d, *v))
            lines.append(f"{float(t)!r},{o.name},{vals}")
    return "\n".join(lines) + "\n"


def _camera_dict(cam: Camera) -> dict:
    keys = ("width", "height", "fx", "fy", "cx", "cy")
    return {**{k: getattr(cam, k) for k in keys}, "dist": [float(v) for v in cam.dist]}


def _sim_block(s: Scenario, frames: int) -> dict:
    """clip.yaml's ``sim`` provenance; the new knobs appear only where they are on."""
    sim = {
        "scenario": s.name,
        "seed": s.seed,
        "speed_kt": s.speed_kt,
        "frames": frames,
        "time_offset_s": s.time_offset_s,
        "ins_noise": to_plain(s.ins_noise),
        "evolution": s.evolution,
        "truth_time_s": 0.0,
    }
    if s.ins_errors.any:
        sim["ins_errors"] = to_plain(s.ins_errors)
    if s.time_jitter_s > 0:
        sim["time_jitter_s"] = s.time_jitter_s
    if s.calibration_error.any:
        sim["calibration_error"] = to_plain(s.calibration_error)
        sim["true_camera"] = _camera_dict(s.camera())
    if s.cloud_motion_on:
        sim["wind_shear_ms_per_km"] = [float(v) for v in s.wind_shear_ms_per_km]
        sim["gusts"] = to_plain(s.gusts)
    if s.weave.on:
        sim["weave"] = to_plain(s.weave)
    return sim


def frame_seconds(size: tuple[int, int]) -> float:
    """About how long one clip frame of ``size`` (w, h) takes to render in one process: 0.02 s
    and 0.7 us per pixel on this project's 2-core machine (sets how many workers pay off)."""
    return 0.02 + 0.7e-6 * size[0] * size[1]


def render_clip(
    scenario: Scenario,
    out: str | Path,
    workers: int | None = None,
    progress: Progress | None = None,
) -> ClipSummary:
    """Render ``scenario`` into the clip folder ``out`` (written aside, then moved into place).

    Args:
        scenario: a validated scenario (``load_scenario``).
        out: the clip folder; an earlier clip there is replaced, other content is refused.
        workers: processes to render with (None: all cores; 1: this process).
        progress: optional progress wrapper ``(iterable, total, desc) -> iterable``.
    """
    out = Path(out)
    world = scenario_world(scenario)
    times = scenario_frame_times(scenario, lambda t: any_cloud_in_view(world, scenario, t))
    with staged_folder(out, "clip.yaml", "clip") as tmp:
        (tmp / "frames").mkdir()
        (tmp / "masks").mkdir()
        jobs = list(enumerate(times.tolist()))
        counts = tuple(
            parallel_map(
                _render_frame,
                jobs,
                workers,
                _init_worker,
                (scenario, str(tmp)),
                progress,
                "render clip",
                work_s=len(jobs) * frame_seconds(scenario.size),
            )
        )
        if scenario.end_distance_m is None:
            # "until the clouds leave the view": drop trailing frames whose mask is empty
            keep = max((i + 1 for i, c in enumerate(counts) if c > 0), default=1)
            for i in range(keep, len(counts)):
                (tmp / "frames" / f"{i:06d}.{scenario.image_format}").unlink()
                (tmp / "masks" / f"{i:06d}.png").unlink()
            times, counts = times[:keep], counts[:keep]
        extra: dict = {
            "wind_ned": [float(v) for v in scenario.wind_ned_ms],
            "terrain_alt_m": float(scenario.ground_alt_m),
        }
        if scenario.cloud_motion_on:
            extra["truth_motion"] = TRUTH_MOTION_FILE
            write_text_atomic(tmp / TRUTH_MOTION_FILE, truth_motion_text(world, times))
        extra["sim"] = _sim_block(scenario, len(times))
        info = ClipInfo(
            fps=scenario.fps,
            camera=scenario.written_camera(),
            origin=GeoOrigin(scenario.origin.lat, scenario.origin.lon, scenario.origin.alt),
            extra=extra,
            nav_accuracy=stated_nav_accuracy(scenario),
        )
        truth = [
            TruthCloud(
                o.name,
                tuple(float(v) for v in (np.add(o.box_lo, o.box_hi) / 2)),
                tuple(float(v) for v in np.subtract(o.box_hi, o.box_lo)),
            )
            for o in world.objects
        ]
        write_clip_header(tmp, info, truth)
        write_text_atomic(tmp / "meta.csv", meta_csv_text(meta_rows(scenario, times)))
    duration = float(times[-1]) if len(times) else 0.0
    return ClipSummary(out, len(times), duration, counts)
