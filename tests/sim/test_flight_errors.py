"""Flight errors of rendered clips: INS bias/random walk/white noise, clock jitter,
calibration error, wind shear and gusts, the stated INS accuracy (issue 12, part 1)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from skysense.core.errors import ConfigError, DataError
from skysense.formats import read_clip
from skysense.formats.clip import NavAccuracy, clip_terrain_alt_m
from skysense.geometry import Pose
from skysense.metrics.truth import clip_truth_motion
from skysense.sim import load_scenario, meta_rows, render_clip, scenario_world
from skysense.sim.clip import stated_nav_accuracy
from skysense.sim.ins_errors import InsErrors, error_components, ins_error_series
from skysense.sim.wind import CloudMotion, gust_series

TIMES = np.arange(0.0, 10.01, 0.5)  # 21 frames over 10 s


def _draws(n: int, **kw: float) -> np.ndarray:
    """(n, F, 3) independent error series from one seeded generator."""
    rng = np.random.default_rng(5)
    args = {"bias": 0.0, "random_walk": 0.0, "white": 0.0, **kw}
    return np.stack([error_components(TIMES, rng=rng, **args) for _ in range(n)])


def test_bias_is_held_for_the_clip_and_has_the_stated_spread():
    e = _draws(3000, bias=2.0)
    assert np.all(e == e[:, :1, :])  # the same value in every frame
    assert e[:, 0, :].std() == pytest.approx(2.0, rel=0.04)
    assert abs(np.corrcoef(e[:, 0, 0], e[:, 0, 1])[0, 1]) < 0.06  # axes drawn independently


def test_random_walk_variance_grows_linearly_with_time():
    """Var(w(t)) = sigma² t: the least-squares slope over the frames is sigma², the start 0."""
    sigma = 0.2
    e = _draws(4000, random_walk=sigma)
    var = e.var(axis=(0, 2))
    assert var[0] == 0.0
    slope = float(np.sum(var * TIMES) / np.sum(TIMES**2))
    assert slope == pytest.approx(sigma**2, rel=0.05)
    assert np.allclose(var, slope * TIMES, atol=0.1 * sigma**2 * TIMES[-1])  # straight line


def test_white_noise_has_the_stated_std_and_no_memory():
    e = _draws(500, white=0.5)
    assert e.std() == pytest.approx(0.5, rel=0.03)
    lag1 = np.mean(e[:, 1:, :] * e[:, :-1, :]) / e.var()
    assert abs(lag1) < 0.03


def test_off_gives_zeros_and_the_right_shapes():
    pos, att = ins_error_series(TIMES, InsErrors(), np.random.default_rng(0))
    assert pos.shape == att.shape == (len(TIMES), 3)
    assert not pos.any() and not att.any()
    assert not InsErrors().any and InsErrors(position_white_m=0.1).any


def test_default_metadata_are_the_ones_recorded_before_flight_errors():
    """meta.csv of a scenario with the old knobs (INS white noise, time offset, wind,
    evolution, distortion), recorded with the renderer at commit 31c85a9 before flight errors
    existed; explicit zero flight errors change nothing."""
    knobs = dict(
        speed_kt=250,
        size=[96, 64],
        max_frames=4,
        fps=0.5,
        wind_ned_ms=[1.0, 5.0, 0.5],
        evolution=0.4,
        ins_noise={"position_m": 2.0, "attitude_deg": 0.1},
        time_offset_s=0.1,
        distortion=[-0.05, 0.01, 0, 0, 0],
    )
    times = np.arange(4) * 2.0
    rows = meta_rows(load_scenario("paper-approach", **knobs), times)
    recorded = [
        (47.95011343242963, 11.600019681478953, 1495.8317295354195, 0.039394153288945126),
        (47.952447343853464, 11.600030610593134, 1499.4125672006626, -0.15084386658168383),
        (47.954755580769266, 11.60003017342565, 1499.1252085178703, -0.13385041775075043),
        (47.95703951729183, 11.599960844644743, 1498.1849069481364, 0.10982688777144303),
    ]
    for row, rec in zip(rows, recorded, strict=True):
        assert (row["lat"], row["lon"], row["alt"], row["roll"]) == pytest.approx(rec, abs=1e-9)
    zero = load_scenario(
        "paper-approach",
        **knobs,
        ins_errors={"position_bias_m": 0.0},
        time_jitter_s=0.0,
        calibration_error={"focal_pct": 0.0},
        wind_shear_ms_per_km=[0, 0, 0],
        gusts={"sigma_ms": 0.0},
    )
    assert meta_rows(zero, times) == rows


def _north_m(rows: list[dict], ref: list[dict]) -> np.ndarray:
    return np.array([(r["lat"] - c["lat"]) * 111_200.0 for r, c in zip(rows, ref, strict=True)])


def test_ins_errors_reach_the_metadata_as_bias_plus_walk():
    times = np.arange(100) / 10.0
    clean = meta_rows(load_scenario("paper-approach", speed_kt=250), times)
    biased = meta_rows(
        load_scenario("paper-approach", speed_kt=250, ins_errors={"position_bias_m": 5.0}), times
    )
    dn = _north_m(biased, clean)
    assert np.ptp(dn) < 0.01 and 0.01 < abs(dn[0]) < 25  # one held offset
    yawed = meta_rows(
        load_scenario(
            "paper-approach", speed_kt=250, ins_errors={"attitude_random_walk_deg_per_sqrt_s": 0.1}
        ),
        times,
    )
    dyaw = np.array([(r["yaw"] + 180) % 360 - 180 for r in yawed])
    assert dyaw[0] == 0.0 and np.all(np.abs(np.diff(dyaw)) < 0.1)  # small steps from 0
    assert np.abs(dyaw).max() > 0.02  # and it wanders


def test_time_jitter_moves_the_written_position_by_speed_times_jitter():
    s = load_scenario("paper-approach", speed_kt=250)
    times = np.arange(400) / 10.0
    jittered = meta_rows(load_scenario("paper-approach", speed_kt=250, time_jitter_s=0.01), times)
    clean = meta_rows(s, times)
    dt = _north_m(jittered, clean) / s.speed_ms
    assert dt.std() == pytest.approx(0.01, rel=0.1) and abs(dt.mean()) < 0.002
    assert [r["t"] for r in jittered] == [r["t"] for r in clean]


def test_stated_nav_accuracy_is_the_root_sum_square_or_the_default():
    s = load_scenario("paper-approach-flightlike")
    acc = stated_nav_accuracy(s)
    assert acc.position_m == pytest.approx(math.sqrt(2.0**2 + 0.5**2 + 0.2**2 * 10))
    assert acc.attitude_deg == pytest.approx(math.sqrt(0.1**2 + 0.02**2 + 0.02**2 * 10))
    assert stated_nav_accuracy(load_scenario("paper-approach")) == NavAccuracy(2.0, 0.1)
    only_pos = load_scenario("paper-approach", ins_errors={"position_white_m": 3.0})
    assert stated_nav_accuracy(only_pos) == NavAccuracy(3.0, 0.1)


TINY = dict(speed_kt=250, size=[64, 48], max_frames=3, fps=0.2)


def test_calibration_error_is_written_but_the_frames_use_the_true_camera(tmp_path: Path):
    cal = {"focal_pct": 0.5, "principal_px": [2.0, -1.5], "distortion": [0.01, 0, 0, 0, 0]}
    render_clip(load_scenario("paper-approach", **TINY), tmp_path / "true", workers=1)
    render_clip(
        load_scenario("paper-approach", **TINY, calibration_error=cal), tmp_path / "cal", workers=1
    )
    true, cal_clip = read_clip(tmp_path / "true"), read_clip(tmp_path / "cal")
    for sub in ("frames", "masks"):
        for p in sorted((tmp_path / "true" / sub).iterdir()):
            assert p.read_bytes() == (tmp_path / "cal" / sub / p.name).read_bytes()
    assert (tmp_path / "true" / "meta.csv").read_bytes() == (
        tmp_path / "cal" / "meta.csv"
    ).read_bytes()
    a, b = true.info.camera, cal_clip.info.camera
    assert (b.fx, b.fy) == pytest.approx((a.fx * 1.005, a.fy * 1.005), rel=1e-12)
    assert (b.cx, b.cy) == (a.cx + 2.0, a.cy - 1.5)
    assert b.dist == pytest.approx(np.add(a.dist, [0.01, 0, 0, 0, 0]))
    sim = yaml.safe_load((tmp_path / "cal" / "clip.yaml").read_text())["sim"]
    assert sim["true_camera"]["fx"] == a.fx and sim["true_camera"]["dist"] == list(a.dist)
    assert "true_camera" not in true.info.extra["sim"]


def _two_heights(**kw: object):
    """A scenario whose cloud ``high`` is 1 km above ``low`` (same along-track distance)."""
    return load_scenario(
        {
            "clouds": [
                {"name": "low", "size_m": [800, 800, 600], "offset_m": [0, -1500, 0]},
                {"name": "high", "size_m": [800, 800, 600], "offset_m": [0, 1500, 1000]},
            ],
            "wind_ned_ms": [0.0, 3.0, 0.0],
            **kw,
        }
    )


def test_shear_makes_a_cloud_one_km_higher_drift_faster_by_the_shear():
    shear = [0.5, 1.5, 0.0]
    world = scenario_world(_two_heights(wind_shear_ms_per_km=shear))
    v = world.drift_velocity(30.0)
    assert v[1] - v[0] == pytest.approx(shear)
    assert world.drift(100.0)[1] - world.drift(100.0)[0] == pytest.approx(np.multiply(shear, 100))
    # each cloud's blobs move rigidly with its own drift
    c0, _ = world.blob_state(0.0)
    c1, _ = world.blob_state(100.0)
    assert np.allclose(c1 - c0, world.drift(100.0)[world.blobs.obj])
    # without shear or gusts the common wind path is kept (no per-cloud motion at all)
    assert scenario_world(_two_heights()).motion is None


def test_per_cloud_motion_with_equal_velocities_renders_like_the_common_wind():
    from dataclasses import replace

    from skysense.sim import render

    s = load_scenario("paper-approach", speed_kt=250, size=[64, 48], wind_ned_ms=[2.0, 9.0, 0.5])
    world = scenario_world(s)
    same = replace(
        world,
        motion=CloudMotion(np.tile(world.wind_ned, (2, 1)), np.zeros(0), np.zeros((0, 2))),
    )
    for t in (0.0, 40.0):
        a = render(world, s.camera(), s.pose(t), t)
        b = render(same, s.camera(), s.pose(t), t)
        assert np.array_equal(a.image, b.image) and np.array_equal(a.mask, b.mask)


def test_gusts_have_the_stated_std_and_correlation_time():
    sigma, tau, step = 0.5, 30.0, 1.0
    t, v = gust_series(np.random.default_rng(3), 300_000.0, step, sigma, tau)
    assert v.shape == (len(t), 2) and t[1] - t[0] == step
    assert v.std(axis=0) == pytest.approx([sigma, sigma], rel=0.05)
    for lag in (1, 30, 60):
        r = np.mean(v[lag:] * v[:-lag], axis=0) / v.var(axis=0)
        assert r == pytest.approx([math.exp(-lag / tau)] * 2, abs=0.04)
    # the displacement is the integral of the held gust, the same for every cloud
    m = CloudMotion(np.zeros((2, 3)), t[:100], v[:100])
    off = m.offsets(37.5)
    assert off[0, :2] == pytest.approx(v[:37].sum(axis=0) * step + v[37] * 0.5)
    assert np.array_equal(off[0], off[1]) and off[0, 2] == 0.0
    # seeded by the scenario: a clip cut short by max_frames sees the same gusts
    full = scenario_world(load_scenario("paper-approach-flightlike"))
    short = scenario_world(load_scenario("paper-approach-flightlike", max_frames=30))
    assert np.array_equal(full.drift(2.95), short.drift(2.95))


def test_sheared_gusty_clip_writes_truth_motion_that_encloses_the_masks(tmp_path: Path):
    s = load_scenario(
        "paper-approach",
        speed_kt=250,
        size=[160, 120],
        max_frames=3,
        fps=0.05,
        wind_ned_ms=[0.0, 10.0, 0.0],
        wind_shear_ms_per_km=[0.0, 20.0, 0.0],
        gusts={"sigma_ms": 3.0, "tau_s": 10.0},
    )
    render_clip(s, tmp_path / "c", workers=1)
    clip = read_clip(tmp_path / "c")
    assert clip.info.extra["truth_motion"] == "truth_motion.csv"
    assert clip.info.extra["wind_ned"] == [0.0, 10.0, 0.0]
    motion = clip_truth_motion(clip)
    last = clip.meta[-1]
    off, vel = motion.at(last["t"])
    assert vel[0] - vel[1] == pytest.approx([0, 20.0 * (0.8 - 0.95), 0])  # large is 150 m lower
    pose = Pose.from_meta(last, clip.info.origin)
    mask = cv2.imread(str(clip.mask_path(last["frame"])), cv2.IMREAD_GRAYSCALE) > 0
    moved = np.zeros(mask.shape, bool)
    still = np.zeros(mask.shape, bool)
    for c, o in zip(clip.truth, off, strict=True):
        for shift, out in ((o, moved), (np.zeros(3), still)):
            uv, _ = pose.project(clip.info.camera, c.corners() + shift)
            hull = np.zeros(mask.shape, np.uint8)
            cv2.fillConvexPoly(hull, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
            out |= cv2.dilate(hull, np.ones((3, 3), np.uint8)).astype(bool)
    assert mask.sum() > 20
    assert not np.any(mask & ~moved)  # inside the moved boxes
    assert np.any(mask & ~still)  # and it did move


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"ins_errors": {"position_white_m": -1.0}}, "ins_errors.position_white_m"),
        ({"ins_errors": {"attitude_bias_deg": 20.0}}, "over 10 deg"),
        ({"time_jitter_s": -0.1}, "time_jitter_s"),
        ({"calibration_error": {"focal_pct": 25.0}}, "focal_pct"),
        ({"calibration_error": {"principal_px": [500.0, 0.0]}}, "principal_px"),
        ({"calibration_error": {"distortion": [2.0, 0, 0, 0, 0]}}, "distortion"),
        ({"gusts": {"sigma_ms": 1.0, "tau_s": 0.0}}, "tau_s"),
        ({"gusts": {"sigma_ms": -1.0}}, "sigma_ms"),
        ({"wind_shear_ms_per_km": [0.0, float("nan"), 0.0]}, "wind_shear_ms_per_km"),
    ],
)
def test_impossible_flight_errors_are_refused(override: dict, message: str):
    with pytest.raises(ConfigError, match=message):
        load_scenario("paper-approach", **override)


def test_flightlike_scenario_switches_everything_on():
    s = load_scenario("paper-approach-flightlike")
    assert s.ins_noise.position_m == 0 and s.ins_errors.position_bias_m == 2.0
    assert s.ins_errors.attitude_random_walk_deg_per_sqrt_s == 0.02
    assert (s.time_offset_s, s.time_jitter_s) == (0.05, 0.005)
    assert s.calibration_error.principal_px == (2.0, -1.5)
    assert s.wind_shear_ms_per_km == (0.0, 1.5, 0.0) and s.gusts.tau_s == 30.0
    assert s.cloud_motion_on and s.evolution == 0.3


@pytest.fixture(scope="module")
def tiny_rendered(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One tiny paper-approach clip, rendered once for the clip.yaml tests below."""
    out = tmp_path_factory.mktemp("tiny") / "c"
    render_clip(load_scenario("paper-approach", **TINY), out, workers=1)
    return out


@pytest.fixture
def clip_copy(tiny_rendered: Path, tmp_path: Path) -> Path:
    """A copy of that clip each test may edit."""
    return Path(shutil.copytree(tiny_rendered, tmp_path / "c"))


def _set_key(clip_dir: Path, key: str, value: object) -> Path:
    """Set (None: remove) one clip.yaml key; returns the file."""
    path = clip_dir / "clip.yaml"
    data = yaml.safe_load(path.read_text())
    if value is None:
        data.pop(key, None)
    else:
        data[key] = value
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("{position_m: -1.0, attitude_deg: 0.1}", "nav_accuracy.position_m must be a positive"),
        ("{position_m: .nan}", "nav_accuracy.position_m"),
        ("{attitude_deg: fine}", "nav_accuracy.attitude_deg"),
        ("{position: 1.0}", "unknown key 'position'"),
        ("3.0", "nav_accuracy must be a mapping"),
        ("{time_offset_s: 90.0}", "nav_accuracy.time_offset_s must be a number within"),
        ("{time_offset_s: soon}", "nav_accuracy.time_offset_s"),
    ],
)
def test_bad_nav_accuracy_names_clip_yaml(clip_copy: Path, value: str, message: str):
    assert read_clip(clip_copy).info.nav_accuracy == NavAccuracy(2.0, 0.1)
    path = _set_key(clip_copy, "nav_accuracy", yaml.safe_load(value))
    with pytest.raises(DataError, match=message) as exc:
        read_clip(clip_copy)
    assert exc.value.path == path


def test_nav_accuracy_round_trips_and_defaults_when_absent(clip_copy: Path):
    _set_key(clip_copy, "nav_accuracy", {"position_m": 0.7, "attitude_deg": 0.03})
    assert read_clip(clip_copy).info.nav_accuracy == NavAccuracy(0.7, 0.03)
    # DESIGN.md's third key: a known clock offset, negative allowed
    _set_key(clip_copy, "nav_accuracy",
             {"position_m": 1.0, "attitude_deg": 0.05, "time_offset_s": -0.02})
    assert read_clip(clip_copy).info.nav_accuracy == NavAccuracy(1.0, 0.05, -0.02)
    _set_key(clip_copy, "nav_accuracy", None)
    info = read_clip(clip_copy).info
    assert info.nav_accuracy == NavAccuracy() and "nav_accuracy" not in info.extra


def test_a_non_mapping_nav_accuracy_is_one_problem_not_two():
    from skysense.core.problems import Problems
    from skysense.formats.clip_yaml import parse_clip_yaml

    data = {
        "format": "skysense-clip/1",
        "fps": 10,
        "camera": {"width": 64, "height": 48, "fx": 50, "fy": 50, "cx": 32, "cy": 24},
        "origin": {"lat": 47.0, "lon": 11.0, "alt": 1000.0},
        "nav_accuracy": 3.0,
    }
    probs = Problems()
    parse_clip_yaml(data, Path("clip.yaml"), probs)
    assert [p.message for p in probs] == [
        "nav_accuracy must be a mapping {position_m, attitude_deg, time_offset_s}, got 3.0"
    ]


@pytest.mark.parametrize("value", ["low", -5000.0])
def test_terrain_is_written_and_a_bad_one_names_clip_yaml(clip_copy: Path, value: object):
    assert clip_terrain_alt_m(read_clip(clip_copy)) == 500.0  # the scenario's ground_alt_m
    path = _set_key(clip_copy, "terrain_alt_m", value)
    with pytest.raises(DataError, match="terrain_alt_m must be a height") as exc:
        read_clip(clip_copy)
    assert exc.value.path == path
    _set_key(clip_copy, "terrain_alt_m", None)  # optional: a clip without it has no terrain
    assert clip_terrain_alt_m(read_clip(clip_copy)) is None
