"""Issue 25: every number an option takes is checked for type, finiteness and range (one line
naming the option, exit 2), and a scenario's frame loop is bounded by what will be rendered."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import click
import pytest

from skysense.cli import main
from skysense.commands._common import (
    COUNT,
    FRACTION,
    FRACTION_OPEN,
    GEO_POINT,
    POSITIVE,
    SEED,
    VECTOR3,
    Vector3,
)
from skysense.core.errors import ConfigError
from skysense.sim import load_scenario, scenario_frame_times
from skysense.sim.scenario import MAX_CLIP_FRAMES

CLIP = ["--clip", "no-clip", "--out", "no-run"]
BAG = ["data", "import-bag", "no-bag", "--out", "no-clip"]


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run", *CLIP, "--baseline-m", "inf"],
         "--baseline-m must be a finite number > 0, got inf"),
        (["run", *CLIP, "--baseline-m", "0"], "--baseline-m must be a finite number > 0, got 0"),
        (["run", *CLIP, "--threads", "-1"],
         "--threads must be a whole number in [1, 1024], got -1"),
        (["run", *CLIP, "--wind-ned", "nan,0,0"], "--wind-ned must be three finite numbers N,E,D"),
        (["run", *CLIP, "--wind-ned", "1,2"], "--wind-ned must be three finite numbers N,E,D"),
        (["run", *CLIP, "--wind-ned", "0,500,0"], "--wind-ned E must be in [-150, 150], got 500"),
        (["run", *CLIP, "--max-frames", "0"], "--max-frames must be a whole number >= 1, got 0"),
        (["run", *CLIP, "--max-frames", "2.5"], "--max-frames must be a whole number >= 1"),
        (["run", *CLIP, "--seed", "-1"], "--seed must be a whole number in [0, 4294967295]"),
        (["run", *CLIP, "--conf", "nan"], "--conf must be a finite number in [0, 1], got nan"),
        (["sim", "clip", "--out", "x", "--speed-kt", "nan"], "--speed-kt must be a finite number"),
        (["sim", "clip", "--out", "x", "--fps", "1e9"],
         "--fps must be a finite number in (0, 1000], got 1e9"),
        (["sim", "dataset", "--out", "x", "--val-frac", "1"], "--val-frac must be a finite number"),
        (["sim", "dataset", "--out", "x", "--channels", "2.0"], "--channels must be a whole"),
        (["sim", "clip", "--out", "x", "--workers", "0"], "--workers must be a whole number >= 1"),
        (["sim", "clip", "--out", "x", "--size", "8x8"],
         "--size must be WIDTHxHEIGHT with both at least 16, got '8x8'"),
        (["segment", "--model", "m.onnx", "a.png", "--out", "o", "--iou", "0"], "--iou must be"),
        (["eval", "--model", "m.onnx", "--data", "d", "--conf", "1"], "in [0, 1), got 1"),
        ([*BAG, "--origin", "95,11,500"], "--origin LAT must be in [-90, 90], got 95"),
        ([*BAG, "--lever-arm", "1e9,0,0"], "--lever-arm X must be in [-100, 100]"),
        ([*BAG, "--max-gap", "-inf"], "--max-gap must be a finite number > 0, got -inf"),
        ([*BAG, "--fps", "abc"], "--fps must be a finite number in (0, 1000], got 'abc'"),
        ([*BAG, "--every", "0"], "--every must be a whole number in [1, 1000000], got 0"),
    ],
)
def test_a_bad_option_is_one_line_naming_it_exit_2(args, expected, capsys) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and err.startswith("error: "), err
    assert expected in err, err
    assert not Path("no-run").exists() and not Path("x").exists()


def test_types_keep_open_and_closed_bounds_and_refuse_non_numbers() -> None:
    assert POSITIVE.convert("1e-300", None, None) == 1e-300
    assert FRACTION.convert("1", None, None) == 1.0 and FRACTION.convert(0, None, None) == 0.0
    for bad in ("1", "nan", "-0.1", "inf", True):
        with pytest.raises(click.BadParameter):
            FRACTION_OPEN.convert(bad, None, None)
    assert COUNT.convert(" 7 ", None, None) == 7
    for bad in ("1.5", "1e3", "0", "", "ten"):
        with pytest.raises(click.BadParameter):
            COUNT.convert(bad, None, None)
    assert SEED.convert("4294967295", None, None) == 2**32 - 1
    with pytest.raises(click.BadParameter):
        SEED.convert("4294967296", None, None)
    assert VECTOR3.convert(" 1, -2.5,3e2", None, None) == (1.0, -2.5, 300.0)
    assert Vector3(limit=2).convert("2,-2,0", None, None) == (2.0, -2.0, 0.0)
    assert GEO_POINT.convert("47.9,359,1500", None, None) == (47.9, 359.0, 1500.0)
    with pytest.raises(click.BadParameter, match="LON must be in"):
        GEO_POINT.convert("47.9,371,1500", None, None)


def test_a_crawl_with_max_frames_3_renders_3_frames_fast(tmp_path: Path) -> None:
    """0.001 kt over the paper's 15 km is 3.5e8 frames; the view search once stepped back
    over all of them before ``--max-frames`` applied (a hang). Now it looks at 3 at most."""
    env = {**os.environ, "NO_ALBUMENTATIONS_UPDATE": "1"}
    args = ["sim", "clip", "--out", str(tmp_path / "c"), "--speed-kt", "0.001",
            "--max-frames", "3", "--size", "64x48", "--workers", "1"]
    res = subprocess.run([sys.executable, "-m", "skysense", *args], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "wrote 3 frames" in res.stdout
    assert len(list((tmp_path / "c" / "frames").iterdir())) == 3


def test_the_view_search_steps_over_max_frames_at_most() -> None:
    s = load_scenario("paper-approach", speed_kt=0.001, max_frames=3, size=[64, 48])
    looked: list[float] = []

    def never_visible(t: float) -> bool:
        looked.append(t)
        return False

    # nothing in view: steps back from frame 2 to frame 0, looking at frames 2 and 1 only
    assert scenario_frame_times(s, never_visible).tolist() == [0.0]
    assert looked == [0.2, 0.1]


@pytest.mark.parametrize("max_frames", [None, 10**9])
def test_a_clip_of_a_billion_frames_is_refused_naming_max_frames(max_frames) -> None:
    s = load_scenario("paper-approach", speed_kt=0.001, max_frames=max_frames)
    with pytest.raises(ConfigError, match=r"scenario 'paper-approach': the clip would have .* "
                       r"frames .* more than the 1,000,000 allowed: set max_frames"):
        scenario_frame_times(s, lambda t: True)


def test_frame_counts_near_the_limit_and_an_underflowing_speed() -> None:
    """end_distance_m 5 km short of the 15 km start at 10 fps: 10,000 m / speed * 10 + 1
    frames: 1 kt is accepted, 0.1 kt refused; 1e-320 kt (whose frame count overflows a
    float) is bounded by max_frames or refused, never an OverflowError."""
    kt = 1852 / 3600
    # 10,000 m at 1 kt (0.5144 m/s) and 10 fps: floor(194,384.0) + 1 = 194,385 frames
    s = load_scenario("paper-approach", speed_kt=1.0, end_distance_m=5000.0)
    assert len(scenario_frame_times(s)) == int(10000 / kt * 10) + 1 == 194_385
    s = load_scenario("paper-approach", speed_kt=0.1, end_distance_m=5000.0)
    with pytest.raises(ConfigError, match="1,943,845 frames"):
        scenario_frame_times(s)
    assert MAX_CLIP_FRAMES == 1_000_000
    s = load_scenario("paper-approach", speed_kt=1e-320, max_frames=2)
    assert len(scenario_frame_times(s, lambda t: True)) == 2
    with pytest.raises(ConfigError, match="the clip would have inf frames"):
        scenario_frame_times(load_scenario("paper-approach", speed_kt=1e-320))
    with pytest.raises(ConfigError, match=r"would have 3\.47e\+305 frames"):
        scenario_frame_times(load_scenario("paper-approach", speed_kt=1e-300))
