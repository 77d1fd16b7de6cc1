"""Clip scenarios: the YAML schema, its validation, the flight path and the scenario's world.

A scenario flies the camera in a straight line at constant speed and altitude from the NED
origin (``origin`` is the start position) along ``heading_deg``, or, with ``weave``, swinging
its heading about it in coordinated turns (``sim.trajectory``). Clouds are placed relative to
a reference point ``start_distance_m`` ahead of the start: ``offset_m`` = (ahead, right, up)
of each truth box's centre from that point. The clip ends at ``end_distance_m`` (along-track
distance still to go to the reference point) or, when that is null, at the first frame in
which no blob of any cloud is in the field of view.

Wind: clouds drift with ``wind_ned_ms``; truth.yaml holds the boxes at t = 0 and clip.yaml
carries ``wind_ned`` (m/s), so the truth at time t is each box shifted by ``wind_ned * t``.
With ``wind_shear_ms_per_km`` or ``gusts`` each cloud drifts with its own velocity
(``sim.wind``) and the clip carries every box's motion in ``truth_motion.csv``.

Flight errors (all off by default): ``ins_noise`` (white, the old knob) and ``ins_errors``
(bias, random walk, white: ``sim.ins_errors``) on the written pose, ``time_offset_s`` and
``time_jitter_s`` on its stamp, and ``calibration_error`` on the written camera; the images
always use the true pose and camera.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np

from skysense.core.checks import Ge, Gt, Interval, checked
from skysense.core.config import load_config, parse_config
from skysense.core.errors import ConfigError
from skysense.core.paths import config_path, known_configs
from skysense.geometry import KNOT_MS, Camera, Pose, rot_z
from skysense.sim.ins_errors import InsErrors
from skysense.sim.trajectory import Weave, along_cross_m, bank_deg, heading_offset_deg
from skysense.sim.wind import Gusts

#: a field of view, degrees
_Fov = Annotated[float, Interval(gt=0, le=179)]
#: an OpenCV distortion coefficient of the rendered camera
_Dist = Annotated[float, Interval(gt=-10, lt=10)]
#: an error added to the written camera's distortion coefficients
_DistDelta = Annotated[float, Interval(gt=-1, lt=1)]
#: a distance within the scenario's world (a cloud's offset), metres
_Offset = Annotated[float, Interval(ge=-100_000, le=100_000)]
#: a height above the sea (the start, the ground), metres
_Alt = Annotated[float, Interval(ge=-1000, le=50_000)]
_Angle = Annotated[float, Interval(ge=-360, le=360)]
_Elevation = Annotated[float, Interval(ge=-90, le=90)]
_WindMs = Annotated[float, Interval(ge=-100, le=100)]
_ShearMsPerKm = Annotated[float, Interval(ge=-50, le=50)]


@dataclass(frozen=True)
@checked("cloud")
class CloudSpec:
    """One cloud of a scenario and its ground-truth box.

    Attributes:
        name: the name in truth.yaml.
        size_m: the truth box's north, east and down extents, metres.
        offset_m: the box centre's (ahead, right, up) offset from the reference point, metres.
        kind: only ``cumulus`` so far.
        density: extinction inside the cloud's blobs, 1/m.
    """

    name: str
    size_m: tuple[float, float, float]
    offset_m: tuple[_Offset, _Offset, _Offset] = (0.0, 0.0, 0.0)
    kind: Literal["cumulus"] = "cumulus"
    density: Annotated[float, Interval(gt=0, le=10)] = 0.03


@dataclass(frozen=True)
@checked("origin")
class Origin:
    """The start position, also the origin of the clip's NED frame (WGS84)."""

    lat: Annotated[float, Interval(ge=-90, le=90)] = 47.95
    lon: Annotated[float, Interval(ge=-180, le=360)] = 11.60
    alt: _Alt = 1500.0


@dataclass(frozen=True)
@checked("ins_noise")
class InsNoise:
    """White Gaussian noise added to the written metadata (the images use the true pose)."""

    position_m: Annotated[float, Ge(0)] = 0.0
    attitude_deg: Annotated[float, Ge(0)] = 0.0


@dataclass(frozen=True)
@checked("calibration_error")
class CalibrationError:
    """How the camera written to clip.yaml differs from the one the frames are rendered with.

    Attributes:
        focal_pct: written fx and fy are the true ones times ``1 + focal_pct / 100``.
        principal_px: (dx, dy) added to the written cx, cy, pixels.
        distortion: added to the written OpenCV coefficients k1, k2, p1, p2, k3.
    """

    focal_pct: Annotated[float, Interval(gt=-20, lt=20)] = 0.0
    principal_px: tuple[float, float] = (0.0, 0.0)
    distortion: tuple[_DistDelta, _DistDelta, _DistDelta, _DistDelta, _DistDelta] = (0.0,) * 5

    @property
    def any(self) -> bool:
        """Whether the written camera differs from the true one."""
        return any(v != 0 for v in (self.focal_pct, *self.principal_px, *self.distortion))


@dataclass(frozen=True)
@checked()
class Scenario:
    """A cloud-approach clip. Every knob beyond the paper's setting is off by default."""

    name: str = "scenario"
    description: str = ""
    fps: Annotated[float, Interval(gt=0, le=1000)] = 10.0
    speed_kt: Annotated[float, Gt(0)] = 70.0
    size: tuple[int, int] = (800, 600)
    fov_deg: tuple[_Fov, _Fov] = (60.0, 45.0)
    distortion: tuple[_Dist, _Dist, _Dist, _Dist, _Dist] = (0.0, 0.0, 0.0, 0.0, 0.0)
    origin: Origin = field(default_factory=Origin)
    ground_alt_m: _Alt = 500.0
    heading_deg: _Angle = 0.0
    pitch_deg: _Elevation = 0.0
    gimbal_tilt_deg: _Elevation = 0.0
    start_distance_m: Annotated[float, Gt(0)] = 15000.0
    end_distance_m: _Offset | None = None
    max_frames: Annotated[int, Ge(1)] | None = None
    clouds: tuple[CloudSpec, ...] = ()
    sun_elevation_deg: _Elevation = 45.0
    sun_azimuth_deg: _Angle = 150.0
    visibility_m: Annotated[float, Gt(0)] = 100000.0
    ins_noise: InsNoise = field(default_factory=InsNoise)
    ins_errors: InsErrors = field(default_factory=InsErrors)
    time_offset_s: Annotated[float, Interval(gt=-60, lt=60)] = 0.0
    time_jitter_s: Annotated[float, Interval(ge=0, lt=1)] = 0.0
    calibration_error: CalibrationError = field(default_factory=CalibrationError)
    wind_ned_ms: tuple[_WindMs, _WindMs, _WindMs] = (0.0, 0.0, 0.0)
    wind_shear_ms_per_km: tuple[_ShearMsPerKm, _ShearMsPerKm, _ShearMsPerKm] = (0.0, 0.0, 0.0)
    gusts: Gusts = field(default_factory=Gusts)
    evolution: Annotated[float, Interval(ge=0, le=1)] = 0.0
    weave: Weave = field(default_factory=Weave)
    channels: Literal[1, 3] = 3
    image_format: Literal["png", "jpg"] = "png"
    seed: Annotated[int, Ge(0)] = 0

    def __post_init__(self) -> None:
        validate_scenario(self)

    @property
    def speed_ms(self) -> float:
        """Ground speed in m/s."""
        return self.speed_kt * KNOT_MS

    def camera(self) -> Camera:
        """The clip's camera: size, field of view and distortion of the scenario."""
        w, h = self.size
        return Camera.from_fov(w, h, self.fov_deg[0], self.fov_deg[1], dist=tuple(self.distortion))

    def written_camera(self) -> Camera:
        """The camera clip.yaml states: the true one with ``calibration_error`` applied."""
        cam = self.camera()
        ce = self.calibration_error
        if not ce.any:
            return cam
        k = 1.0 + ce.focal_pct / 100.0
        return Camera(
            cam.width,
            cam.height,
            cam.fx * k,
            cam.fy * k,
            cam.cx + ce.principal_px[0],
            cam.cy + ce.principal_px[1],
            tuple(float(a + b) for a, b in zip(cam.dist, ce.distortion, strict=True)),
        )

    @property
    def cloud_motion_on(self) -> bool:
        """Whether clouds drift on their own (wind shear or gusts) rather than all together."""
        return any(v != 0 for v in self.wind_shear_ms_per_km) or self.gusts.sigma_ms > 0

    def heading_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors (NED) ahead and to the right along the flight path."""
        r = rot_z(np.radians(self.heading_deg))
        return r @ np.array([1.0, 0.0, 0.0]), r @ np.array([0.0, 1.0, 0.0])

    def reference_point(self) -> np.ndarray:
        """The point ``start_distance_m`` ahead of the start (NED)."""
        ahead, _ = self.heading_vectors()
        return ahead * self.start_distance_m

    def box_centers(self) -> np.ndarray:
        """(C, 3) truth box centres in NED at t = 0."""
        ahead, right = self.heading_vectors()
        up = np.array([0.0, 0.0, -1.0])
        ref = self.reference_point()
        return np.array(
            [
                ref + c.offset_m[0] * ahead + c.offset_m[1] * right + c.offset_m[2] * up
                for c in self.clouds
            ]
        ).reshape(-1, 3)

    def position(self, t: np.ndarray | float) -> np.ndarray:
        """The aircraft's (and camera's) NED position at time(s) t, shape (..., 3)."""
        ahead, right = self.heading_vectors()
        if not self.weave.on:
            return np.asarray(t, dtype=float)[..., None] * self.speed_ms * ahead
        ac = along_cross_m(t, self.speed_ms, self.weave)
        return ac[..., :1] * ahead + ac[..., 1:] * right

    def attitude_deg(self, t: float) -> np.ndarray:
        """(3,) the aircraft's true roll, pitch and yaw at time t, degrees."""
        if not self.weave.on:
            return np.array([0.0, self.pitch_deg, self.heading_deg])
        roll = float(bank_deg(t, self.speed_ms, self.weave))
        yaw = self.heading_deg + float(heading_offset_deg(t, self.weave))
        return np.array([roll, self.pitch_deg, yaw])

    def pan_deg(self, t: float) -> float:
        """The gimbal's pan at time t, degrees: against the heading's swing with
        ``weave.steady_camera``, otherwise 0 (the camera looks along the body)."""
        if not (self.weave.on and self.weave.steady_camera):
            return 0.0
        return -float(heading_offset_deg(t, self.weave))

    def pose(self, t: float) -> Pose:
        """The true camera pose at time t."""
        roll, pitch, yaw = self.attitude_deg(t)
        pos = self.position(t)
        return Pose.from_attitude(
            pos, roll, pitch, yaw, self.pan_deg(t), self.gimbal_tilt_deg, 0.0
        )


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ConfigError(msg)


def validate_scenario(s: Scenario) -> None:
    """Reject impossible scenarios before anything is rendered (raises ConfigError).

    Each field's own range is declared on it (``@checked``); these are the rules across
    fields and those of the nested ``weave``, ``gusts`` and ``ins_errors``.
    """
    _check(
        s.size[0] >= 32 and s.size[1] >= 32,
        f"size must be at least 32x32, got {s.size[0]}x{s.size[1]}",
    )
    _check(s.size[0] * s.size[1] <= 4096 * 4096, f"size {s.size[0]}x{s.size[1]} is too large")
    _check(len(s.clouds) > 0, "clouds: a scenario needs at least one cloud")
    names = [c.name for c in s.clouds]
    _check(len(set(names)) == len(names), f"clouds: names must be unique, got {names}")
    for c in s.clouds:
        _check(
            all(v > 0 for v in c.size_m),
            f"clouds[{c.name}].size_m must be positive, got {list(c.size_m)}",
        )
        _check(
            all(v <= 50000 for v in c.size_m),
            f"clouds[{c.name}].size_m over 50 km: {list(c.size_m)}",
        )
    if s.end_distance_m is not None:
        _check(
            s.end_distance_m < s.start_distance_m,
            f"end_distance_m ({s.end_distance_m}) must be below "
            f"start_distance_m ({s.start_distance_m})",
        )
    _check(
        np.isfinite(s.weave.amplitude_deg) and 0 <= s.weave.amplitude_deg <= 45
        and np.isfinite(s.weave.period_s) and s.weave.period_s >= 5,
        f"weave: amplitude_deg must be in [0, 45] and period_s >= 5, got "
        f"{s.weave.amplitude_deg} and {s.weave.period_s}",
    )
    _validate_flight_errors(s)
    _check(
        s.ground_alt_m < s.origin.alt,
        f"ground_alt_m ({s.ground_alt_m}) must be below origin.alt ({s.origin.alt})",
    )
    if any(abs(d) > 0 for d in s.distortion):
        s.camera()  # Camera checks the coefficients' count; the renderer undistorts with OpenCV
    centers = s.box_centers()
    ground_d = s.origin.alt - s.ground_alt_m
    for c, ctr in zip(s.clouds, centers, strict=True):
        _check(ctr[2] + c.size_m[2] / 2 < ground_d, f"clouds[{c.name}] reaches below the ground")


def _validate_flight_errors(s: Scenario) -> None:
    """The INS, clock, calibration and atmosphere knobs (raises ConfigError)."""
    for name, v in zip(
        (f.name for f in dataclasses.fields(InsErrors)), s.ins_errors.values(), strict=True
    ):
        _check(np.isfinite(v) and v >= 0, f"ins_errors.{name} must be >= 0, got {v}")
    _check(
        max(s.ins_errors.values()[:3]) <= 10,
        f"ins_errors: attitude errors over 10 deg: {list(s.ins_errors.values()[:3])}",
    )
    ce = s.calibration_error
    _check(
        abs(ce.principal_px[0]) < s.size[0] / 4
        and abs(ce.principal_px[1]) < s.size[1] / 4,
        f"calibration_error.principal_px must be within a quarter of the image size, "
        f"got {list(ce.principal_px)}",
    )
    g = s.gusts
    _check(
        np.isfinite(g.sigma_ms) and 0 <= g.sigma_ms <= 30,
        f"gusts.sigma_ms must be in [0, 30] m/s, got {g.sigma_ms}",
    )
    _check(np.isfinite(g.tau_s) and g.tau_s > 0, f"gusts.tau_s must be > 0 s, got {g.tau_s}")


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A scenario name (``paper-approach``) or a YAML path -> the YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        if not p.is_file():
            raise ConfigError("scenario file not found", p)
        return p
    try:
        return config_path(f"scenarios/{name_or_path}.yaml")
    except ConfigError:
        known = known_configs("scenarios")
        raise ConfigError(
            f"unknown scenario {str(name_or_path)!r} (known: {', '.join(known) or 'none'}; "
            "or give a YAML path)"
        ) from None


def load_scenario(name_or_path: str | Path | dict, **overrides: object) -> Scenario:
    """Load a scenario by name, path or mapping, with keyword overrides (``speed_kt=250``).

    Raises:
        ConfigError: unknown scenario, unknown key, wrong type or an impossible value, with
            the file named.
    """
    ov = {
        k: (list(v) if isinstance(v, tuple) else v) for k, v in overrides.items() if v is not None
    }
    if isinstance(name_or_path, dict):
        try:
            return parse_config(name_or_path, Scenario, source="<scenario>", overrides=ov)
        except ConfigError as exc:
            raise ConfigError(exc.message, exc.path or "<scenario>") from exc
    path = resolve_scenario_path(name_or_path)
    try:
        return load_config(path, Scenario, overrides=ov)
    except ConfigError as exc:
        if exc.path is None:
            raise ConfigError(exc.message, path) from exc
        raise


#: the most frames a clip may have (a day's flight at 10 fps is 864,000): a scenario that
#: would render more is refused, before anything is rendered, unless max_frames bounds it
MAX_CLIP_FRAMES = 1_000_000


def _frames_to_end(s: Scenario) -> float:
    """Frames to the end distance, or until the aircraft is past every box's far side (with a
    weave, at least that far: its along-track progress is bounded below, not integrated);
    a float, so that a crawl (``speed_kt: 0.001``) gives a large number, not an overflow."""
    # a weave progresses along track at cos(amplitude) of the speed at worst
    speed = s.speed_ms * np.cos(np.radians(s.weave.amplitude_deg))
    if s.end_distance_m is not None:
        dist = s.start_distance_m - s.end_distance_m
    else:
        centers = s.box_centers()
        ahead, _ = s.heading_vectors()
        dist = max(
            float((ctr @ ahead) + np.linalg.norm(c.size_m) / 2)
            for c, ctr in zip(s.clouds, centers, strict=True)
        )
    dist = max(float(dist), 0.0)
    if dist == 0.0:
        return 1.0
    with np.errstate(divide="ignore", over="ignore"):
        frames = dist / speed * s.fps if speed > 0 else np.inf
    return (np.floor(frames) if s.end_distance_m is not None else np.ceil(frames)) + 1.0


def _frame_count(s: Scenario) -> int:
    """The frames a clip of ``s`` renders at most: to its end, cut at ``max_frames``.

    Raises:
        ConfigError: more than ``MAX_CLIP_FRAMES`` frames, naming what to change.
    """
    n = _frames_to_end(s)
    if s.max_frames is not None:
        n = min(n, float(s.max_frames))
    if not n <= MAX_CLIP_FRAMES:
        shown = f"{n:,.0f}" if n < 1e15 else f"{n:.3g}"
        raise ConfigError(
            f"scenario {s.name!r}: the clip would have {shown} frames "
            f"({s.start_distance_m:g} m at {s.speed_kt:g} kt and {s.fps:g} fps), more than the "
            f"{MAX_CLIP_FRAMES:,} allowed: "
            "set max_frames (--max-frames), end_distance_m or a higher speed_kt"
        )
    return int(n)


def scenario_duration_bound(s: Scenario) -> float:
    """The latest frame time a clip of ``s`` can have, s (before cutting at the view)."""
    return (_frame_count(s) - 1) / s.fps


def scenario_frame_times(s: Scenario, world_visible: object = None) -> np.ndarray:
    """Frame times from t = 0 until the end distance, the clouds leaving view, or max_frames.

    The frame count is cut at ``max_frames`` before the view is looked at, so the search for
    the last frame with a cloud in view steps over at most the frames that will be rendered.

    Args:
        s: the scenario.
        world_visible: a callable ``t -> bool`` saying whether any cloud is in view at t; used
            when ``end_distance_m`` is null.

    Raises:
        ConfigError: the clip would have more than ``MAX_CLIP_FRAMES`` frames.
    """
    dt = 1.0 / s.fps
    n = _frame_count(s)
    if s.end_distance_m is None and world_visible is not None:
        # cut at the last frame in which a cloud is visible
        while n > 1 and not world_visible((n - 1) * dt):
            n -= 1
    return np.arange(n) * dt
