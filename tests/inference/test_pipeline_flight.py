"""The pipeline's flight-condition parts (issue 12) on synthetic scenes: the online wind estimate
and the sliding-window adjustment, switched by ``configs/pipeline/flight.yaml``.

The scene is drawn here, not by skysense's renderer: each cloud is a flat grey disc (the
projection of a 1 km sphere, so its edge has no corners) carrying dark Gaussian dots, each the
image of one cloud point in a ±200 m slab. The dots are the features: their centres are exact
projections, so the tracks measure true points and the truth of every triangulated point is
known. The camera flies north at 128 m/s (250 kt) looking ahead, one frame per 201 m (every
frame is a sample frame at flight.yaml's 200 m baseline); the clouds are 7.5–9 km ahead and
drift with the planted wind (cloud and dots move by ``w t``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skysense.core.errors import ConfigError
from skysense.formats.clip_types import NavAccuracy
from skysense.geometry import Camera, GeoOrigin, Pose, ned_to_geodetic
from skysense.inference.config import PipelineConfig, load_pipeline_config
from skysense.inference.pipeline import ESTIMATE_KEYS, Pipeline, Update

ORIGIN = GeoOrigin(47.95, 11.60, 1500.0)
CAM = Camera.from_fov(800, 600, 60.0, 45.0)
SPEED_MS = 128.0
STEP_M = 201.0  # just over flight.yaml's 200 m baseline: every frame is a sample frame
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
    return load_pipeline_config("flight", dict(overrides))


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


@pytest.fixture(scope="module")
def windy() -> Scene:
    """Clouds drifting east (across track) at 5 m/s while the camera flies north."""
    return Scene.build(wind_ned=(0.0, 5.0, 0.0))


@pytest.fixture(scope="module")
def shaky() -> Scene:
    """Still air; the metadata's yaw and pitch carry 0.05° of white noise per frame."""
    return Scene.build(att_noise_deg=0.05, seed=1)


# --- 1. the online wind estimate -----------------------------------------------------------


def test_estimated_cross_track_wind_is_found_and_removed(windy: Scene) -> None:
    """flight.yaml with the adjustment off: after 14 sample frames (2.8 km, 22 s) the east wind
    is within 1 m/s of the planted 5 m/s and the along-track (north, unobservable in straight
    flight) stays at the calm-air prior. Removing it is what makes the depths right: with the
    estimate off the 5 m/s drift reads as parallax and the points sit hundreds of metres off
    along their rays (about 500 m against 15 m when this was written)."""
    frames = 14
    on = make_pipeline(flight_config(**{"adjustment.enabled": False}))
    ups_on = drive(on, windy, frames)
    w = on.wind_ned()
    assert w is not None
    assert w[1] == pytest.approx(5.0, abs=1.0), w
    assert abs(w[0]) < 0.5 and abs(w[2]) < 0.5, w
    last = ups_on[-1].estimates
    assert last["wind_updates"] >= frames - 4  # a measurement every frame from 3 views on
    assert (last["wind_n_ms"], last["wind_e_ms"], last["wind_d_ms"]) == tuple(float(v) for v in w)
    # the cross-track (east) sigma falls below the prior's 5 m/s; the along-track one stays at
    # the prior's (held, not measured), and wind_sigma_ms reports the larger, honestly
    assert 0 < on.wind_filter.sigma_ms[1] < 5.0
    assert last["wind_sigma_ms"] == pytest.approx(max(on.wind_filter.sigma_ms[:2]))
    # the filter tightens as tracks lengthen: the east estimate approaches 5 from below
    east = [u.estimates["wind_e_ms"] for u in ups_on]
    assert east[0] == 0.0 and abs(east[-1] - 5) < abs(east[4] - 5)

    off = make_pipeline(
        flight_config(**{"adjustment.enabled": False, "wind.estimate.enabled": False})
    )
    ups_off = drive(off, windy, frames)
    assert off.wind_ned() is None
    assert all(math.isnan(u.estimates["wind_e_ms"]) for u in ups_off)
    err_on = np.nanmedian([median_error(windy, u) for u in ups_on[-4:]])
    err_off = np.nanmedian([median_error(windy, u) for u in ups_off[-4:]])
    assert err_on < 0.25 * err_off, (err_on, err_off)
    assert err_on < 100.0, err_on


def test_given_wind_is_the_prior_and_without_estimate_is_removed_as_given() -> None:
    """``wind.ned_ms`` with ``remove``: the estimate's start when it is on, returned unchanged
    (no filter) when it is off."""
    given = {"wind.ned_ms": [1.0, -2.0, 0.0]}
    pipe = make_pipeline(flight_config(**given, **{"wind.estimate.enabled": False}))
    assert pipe.wind_filter is None
    np.testing.assert_array_equal(pipe.wind_ned(), [1.0, -2.0, 0.0])
    pipe = make_pipeline(flight_config(**given))
    assert pipe.wind_filter is not None
    np.testing.assert_array_equal(pipe.wind_ned(), [1.0, -2.0, 0.0])


# --- 2. the sliding-window adjustment ------------------------------------------------------


def test_adjustment_pulls_points_to_the_truth_under_attitude_noise(shaky: Scene) -> None:
    """0.05° white noise on the metadata's yaw and pitch, exact pixels, still air, the wind
    estimate off (to see the adjustment alone): with the adjustment the triangulated points
    lie far closer to the true cloud points (median along-ray error about 40 m against 190 m
    when this was written)."""
    frames = 12
    runs = {}
    for adj in (False, True):
        cfg = flight_config(**{"adjustment.enabled": adj, "wind.estimate.enabled": False})
        pipe = make_pipeline(cfg, nav_deg=0.05)
        assert pipe.prior_sigmas == (0.5, 0.05)  # nav_accuracy, the config sets none
        runs[adj] = (pipe, drive(pipe, shaky, frames))
    err = {
        adj: float(np.nanmedian([median_error(shaky, u) for u in ups[1:]]))
        for adj, (_, ups) in runs.items()
    }
    assert err[True] < 0.5 * err[False], err
    assert err[True] < 100.0, err
    window = runs[True][0].config.adjustment.window
    for up in runs[True][1]:
        e = up.estimates
        if up.sample_index == 0:  # one view: nothing to adjust
            assert math.isnan(e["adjust_ms"]) and math.isnan(e["adjust_views"])
            continue
        assert 2 <= e["adjust_views"] <= window
        assert e["adjust_views"] == min(up.sample_index + 1, window)
        assert e["adjust_ms"] > 0
        assert 0 < e["adjust_cost_ratio"] <= 1.0  # it never ends above where it started
        assert math.isnan(e["time_offset_s"])  # estimate_time_offset is off
    assert runs[True][0]._adjusted  # refined poses are held for the live tracks' views
    assert all(math.isnan(u.estimates["adjust_ms"]) for u in runs[False][1])
    assert not runs[False][0]._adjusted


# --- 3. the estimates' keys and the run's columns ------------------------------------------


def test_views_between_adjustments_take_the_latest_correction(shaky: Scene) -> None:
    """adjustment.min_interval_s: with a long interval only the first possible sample frame
    is adjusted; later views are not adjusted but corrected as that adjustment corrected its
    newest view (the INS error is mostly bias and slow drift), R = dR R_ins, C = C_ins + dC."""
    pipe = make_pipeline(
        flight_config(**{"adjustment.min_interval_s": 1e6, "wind.estimate.enabled": False})
    )
    ups = drive(pipe, shaky, 6)
    done = [u.sample_index for u in ups if math.isfinite(u.estimates["adjust_ms"])]
    assert done == [1]  # the first frame with a two-view track, and never again
    dR, dC = pipe._correction
    assert np.degrees(np.linalg.norm(Rotation.from_matrix(dR).as_rotvec())) > 1e-4  # it moved
    tr = max(pipe.tracks, key=lambda t: t.n_views)
    for s_idx, ins, got in zip(tr.samples, tr.poses, pipe._track_poses(tr), strict=True):
        if s_idx in pipe._adjusted:
            assert got is pipe._adjusted[s_idx]
        else:
            np.testing.assert_allclose(got.R_nc, dR @ ins.R_nc, atol=1e-12)
            np.testing.assert_allclose(got.C, ins.C + dC, atol=1e-9)
    assert any(s_idx not in pipe._adjusted for s_idx in tr.samples)


@pytest.mark.parametrize("name", ["default", "flight"])
def test_estimate_keys_always_exist(windy: Scene, name: str) -> None:
    """Sample frames, frames between them and rows without a pose all carry every
    ``ESTIMATE_KEYS`` key; a part that is off leaves its keys NaN."""
    pipe = make_pipeline(load_pipeline_config(name, {"sampling.baseline_m": 200.0}))
    bad = meta_row(99, 0.5 * DT_S) | {"lat": math.nan}
    steps = [
        ("sample", *windy.render(0), windy.meta(0)),
        ("between", None, None, meta_row(50, 0.5 * DT_S)),
        ("skipped", None, None, bad),
        ("sample", *windy.render(1), windy.meta(1)),
        ("sample", *windy.render(2), windy.meta(2)),
    ]
    ups = []
    for kind, img, mask, meta in steps:
        up = pipe.step(img, meta, mask)
        assert up.is_sample == (kind == "sample") and up.skipped == (kind == "skipped")
        assert tuple(up.estimates) == ESTIMATE_KEYS
        assert all(isinstance(v, float) for v in up.estimates.values())
        if kind == "sample":
            ups.append(up)
    if name == "default":
        assert all(math.isnan(v) for u in ups for v in u.estimates.values())
        return
    for u in ups:
        for k in ("wind_n_ms", "wind_e_ms", "wind_d_ms", "wind_sigma_ms", "wind_updates"):
            assert math.isfinite(u.estimates[k]), (u.sample_index, k)
        assert math.isnan(u.estimates["time_offset_s"])
    assert math.isnan(ups[0].estimates["adjust_ms"])
    assert all(math.isfinite(u.estimates["adjust_ms"]) for u in ups[1:])


@pytest.fixture(scope="module")
def sim_clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from skysense.cli import main

    out = tmp_path_factory.mktemp("flightclip") / "clip"
    # 2.5 fps at 250 kt: 51 m between frames, a sample frame each at a 50 m baseline
    args = "--scenario paper-approach --speed-kt 250 --fps 2.5 --size 320x240 --max-frames 6"
    assert main(["sim", "clip", *args.split(), "--workers", "1", "--out", str(out)]) == 0
    return out


WIND_COLUMNS = ("wind_n_ms", "wind_e_ms", "wind_d_ms", "wind_sigma_ms", "wind_updates", "wind_ms")


@pytest.mark.parametrize("name", ["default", "flight"])
def test_iterations_csv_has_the_wind_columns_filled_only_with_flight(
    sim_clip: Path, tmp_path: Path, name: str
) -> None:
    from skysense.formats import read_clip
    from skysense.formats.run import ITERATION_COLUMNS, read_iterations_csv
    from skysense.inference.runner import run_clip

    cfg = load_pipeline_config(name, {"sampling.baseline_m": 50.0})
    run_clip(read_clip(sim_clip), tmp_path / "run", cfg, mask_source="truth", show_progress=False)
    header = (tmp_path / "run" / "iterations.csv").read_text().splitlines()[0].split(",")
    assert set(ESTIMATE_KEYS) <= set(header) and tuple(header) == ITERATION_COLUMNS
    rows = read_iterations_csv(tmp_path / "run" / "iterations.csv")
    assert len(rows) == 6
    cells = [r[c] for r in rows for c in WIND_COLUMNS]
    adjust = [r["adjust_ms"] for r in rows[1:]]  # from the second sample frame on
    if name == "flight":
        assert all(math.isfinite(v) for v in cells)
        # flight.yaml adjusts at most every adjustment.min_interval_s: the first possible
        # sample frame is adjusted, later ones only once that much time has passed
        gap = cfg.adjustment.min_interval_s
        done = [r["t"] for r in rows[1:] if math.isfinite(r["adjust_ms"])]
        assert math.isfinite(adjust[0]) and adjust[0] > 0
        assert all(b - a >= gap - 1e-9 for a, b in itertools.pairwise(done))
        assert all(
            math.isfinite(r["adjust_ms"]) or r["t"] - max(d for d in done if d <= r["t"]) < gap
            for r in rows[1:]
        )
        assert rows[-1]["wind_updates"] >= 1  # tracks of 3 views measured the wind
    else:
        assert all(math.isnan(v) for v in cells + adjust)


# --- 4. bounded memory ---------------------------------------------------------------------


def test_pose_memory_is_bounded_by_the_live_tracks(windy: Scene) -> None:
    """With 3 tracks of at most 4 views, 16 sample frames leave no more INS or adjusted poses
    than the live tracks use (plus the current frame's): the bound, 3 * 4 + 1 = 13, is below
    the frame count, so keeping every frame would fail it."""
    cfg = flight_config(**{"tracking.max_tracks": 3, "tracking.max_frames_per_track": 4})
    pipe = make_pipeline(cfg)
    bound = cfg.tracking.max_tracks * cfg.tracking.max_frames_per_track + 1
    assert bound < 16
    for i in range(16):
        img, mask = windy.render(i)
        up = pipe.step(img, windy.meta(i), mask)
        used = {s for tr in pipe.tracks for s in tr.samples} | {up.sample_index}
        assert set(pipe._ins) <= used and set(pipe._adjusted) <= used, i
        assert len(pipe._ins) <= bound and len(pipe._adjusted) <= bound
        assert len(pipe.tracks) <= cfg.tracking.max_tracks
    assert pipe._adjusted  # the adjustment ran and its poses are kept for the live views
    assert math.isfinite(up.estimates["adjust_ms"]) and len(up.points) > 0


# --- 5. configuration ---------------------------------------------------------------------


def test_flight_preset_switches_both_parts_on() -> None:
    cfg = load_pipeline_config("flight")
    assert cfg.wind.estimate.enabled and cfg.adjustment.enabled
    default = load_pipeline_config("default")
    assert not default.wind.estimate.enabled and not default.adjustment.enabled


@pytest.mark.parametrize(
    "override,names",
    [
        ({"adjustment.window": 1}, "window"),
        ({"wind.estimate.floor_sigma_m": -1.0}, "floor_sigma_m"),
        ({"adjustment.loss_px": 0.0}, "loss_px"),
        ({"wind.estimate.min_views": 2}, "min_views"),
    ],
    ids=["window-1", "floor-negative", "loss-zero", "min-views-2"],
)
def test_bad_flight_settings_raise_config_error(override: dict, names: str) -> None:
    with pytest.raises(ConfigError, match=names):
        load_pipeline_config("flight", override)
