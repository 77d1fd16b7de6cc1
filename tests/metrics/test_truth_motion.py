"""truth_motion.csv: each truth box's offset and drift at any time, for the scorer; its
checks; the clip reader's ``truth_motion`` key; the run's per-cloud truth and true wind."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from skysense.core.errors import DataError
from skysense.formats import read_clip
from skysense.formats.clip import inspect_clip
from skysense.metrics.truth import (
    TRUTH_MOTION_COLUMNS,
    TruthMotion,
    clip_truth_motion,
    read_truth_motion,
)

HEADER = ",".join(TRUTH_MOTION_COLUMNS)
#: two clouds; ``a`` moves east at 2 m/s then 4 m/s, ``b`` north at 1 m/s
GOOD = f"""{HEADER}
0,a,0,0,0,0,2,0
0,b,0,0,0,1,0,0
10,a,0,20,0,0,4,0
10,b,10,0,0,1,0,0
20,a,0,60,0,0,4,0
20,b,20,0,0,1,0,0
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "truth_motion.csv"
    p.write_text(text)
    return p


def test_offsets_and_velocities_interpolate_linearly(tmp_path: Path):
    m = read_truth_motion(_write(tmp_path, GOOD), ["a", "b"])
    off, vel = m.at(5.0)
    assert off.shape == vel.shape == (2, 3)
    assert off.tolist() == [[0, 10, 0], [5, 0, 0]]
    assert vel.tolist() == [[0, 3, 0], [1, 0, 0]]  # halfway from 2 to 4 m/s
    assert m.at(10.0)[0].tolist() == [[0, 20, 0], [10, 0, 0]]
    # beyond the file the boxes move on with the velocity at its end (and before its start)
    assert m.at(25.0)[0].tolist() == [[0, 80, 0], [25, 0, 0]]
    assert m.at(-1.0)[0].tolist() == [[0, -2, 0], [-1, 0, 0]]


def test_without_a_file_every_box_drifts_with_the_wind():
    m = TruthMotion(("a", "b"), wind=np.array([1.0, -2.0, 0.0]), t0=3.0)
    off, vel = m.at(5.0)
    assert off.tolist() == [[2, -4, 0], [2, -4, 0]]
    assert vel.tolist() == [[1, -2, 0], [1, -2, 0]]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (GOOD.replace(",vd_ms", ""), "missing column 'vd_ms'"),
        (GOOD.replace("10,a,0,20", "10,a,x,20"), "line 4: north_m is not a number: 'x'"),
        (GOOD.replace("10,a,0,20", "10,a,nan,20"), "north_m is not a number"),
        (GOOD.replace("20,b", "20,c"), "unknown cloud 'c'"),
        (GOOD.replace("20,a,0,60", "5,a,0,60"), "cloud 'a': t does not increase"),
        (GOOD.replace("10,b", "0,b"), "cloud 'b': t does not increase"),
        (HEADER + "\n0,a,0,0,0,0,2,0\n", "cloud 'b' of truth.yaml has no rows"),
        ("", "missing column 't'"),
        (GOOD.replace("0,b,0,0,0,1,0,0", "0,b,0,0"), "line 3: 4 cells"),
    ],
)
def test_a_bad_file_is_a_data_error_naming_it(tmp_path: Path, text: str, message: str):
    path = _write(tmp_path, text)
    with pytest.raises(DataError, match=message) as exc:
        read_truth_motion(path, ["a", "b"])
    assert exc.value.path == path and "\n" not in str(exc.value)


TINY = {"speed_kt": 250, "size": [64, 48], "max_frames": 3, "fps": 0.2}


def _rendered(tmp_path: Path, **kw: object) -> Path:
    from skysense.sim import load_scenario, render_clip

    s = load_scenario("paper-approach", **TINY, **kw)
    render_clip(s, tmp_path / "c", workers=1)
    return tmp_path / "c"


def test_rendered_truth_motion_round_trips_exactly(tmp_path: Path):
    from skysense.sim import load_scenario, scenario_world

    kw = {
        "wind_ned_ms": [0.0, 3.0, 0.0],
        "wind_shear_ms_per_km": [0.0, 1.5, 0.3],
        "gusts": {"sigma_ms": 0.5, "tau_s": 30.0},
    }
    root = _rendered(tmp_path, **kw)
    world = scenario_world(load_scenario("paper-approach", **TINY, **kw))
    clip = read_clip(root)
    m = clip_truth_motion(clip)
    assert m.names == ("large", "small") and m.stated
    for row in clip.meta:
        off, vel = m.at(row["t"])
        assert np.array_equal(off, world.drift(row["t"]))
        assert np.array_equal(vel, world.drift_velocity(row["t"]))
    assert m.at(0.0)[0].tolist() == [[0, 0, 0], [0, 0, 0]]  # truth.yaml is at t = 0
    # between frames: linear in the file
    mid = 0.5 * (clip.meta[0]["t"] + clip.meta[1]["t"])
    expect = 0.5 * (world.drift(clip.meta[0]["t"]) + world.drift(clip.meta[1]["t"]))
    assert np.allclose(m.at(mid)[0], expect)


def test_constant_wind_clip_has_no_file_and_falls_back_to_wind(tmp_path: Path):
    root = _rendered(tmp_path, wind_ned_ms=[0.0, 3.0, 0.0])
    assert not (root / "truth_motion.csv").exists()
    clip = read_clip(root)
    assert "truth_motion" not in clip.info.extra
    off, vel = clip_truth_motion(clip).at(10.0)
    assert off.tolist() == [[0, 30, 0], [0, 30, 0]] and vel.tolist() == [[0, 3, 0], [0, 3, 0]]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("gone.csv", "truth_motion: gone.csv missing"),
        ("../truth_motion.csv", "truth_motion must name a file inside the clip folder"),
        ("/etc/passwd", "truth_motion must name a file inside the clip folder"),
        (3, "truth_motion must name a file"),
    ],
)
def test_the_reader_checks_the_truth_motion_key(tmp_path: Path, value: object, message: str):
    root = _rendered(tmp_path, wind_shear_ms_per_km=[0.0, 2.0, 0.0])
    assert read_clip(root).info.extra["truth_motion"] == "truth_motion.csv"
    data = yaml.safe_load((root / "clip.yaml").read_text())
    data["truth_motion"] = value
    (root / "clip.yaml").write_text(yaml.safe_dump(data))
    clip, probs = inspect_clip(root)
    assert clip is None and any(message in str(p) for p in probs)
    with pytest.raises(DataError, match=message):
        read_clip(root)


def test_run_recorder_shifts_each_box_and_reports_the_nearest_clouds_drift(tmp_path: Path):
    """The scorer's per-cloud truth: a box moved by its own offset; true wind = the drift of
    the cloud whose (moved) centre is nearest the camera; NaN without truth."""
    from skysense.geometry import Pose
    from skysense.inference.config import PipelineConfig
    from skysense.inference.pipeline import Pipeline, Update
    from skysense.inference.recording import RunRecorder

    root = _rendered(tmp_path, wind_shear_ms_per_km=[0.0, 2.0, 0.0])
    (root / "truth_motion.csv").write_text(GOOD.replace(",a,", ",large,").replace(",b,", ",small,"))
    clip = read_clip(root)
    pipe = Pipeline(PipelineConfig(), None, clip.info.camera)
    small = np.asarray(next(c.center_ned for c in clip.truth if c.name == "small"))
    rec = RunRecorder(pipe, clip, (), len(clip))
    at = small + np.array([5.0, 0.0, 50.0])  # 50 m below small's centre at t = 5 (5 m north)
    rec.add(0, Update(0, 5.0, is_sample=True, pose=Pose.from_attitude(at, 0, 0, 0)), False)
    row = rec.rows[-1]
    assert (row["true_wind_n"], row["true_wind_e"], row["true_wind_d"]) == (1.0, 0.0, 0.0)
    assert row["dist_nearest_cloud_m"] == pytest.approx(50.0)

    (root / "truth.yaml").unlink()
    bare = read_clip(root)
    rec = RunRecorder(Pipeline(PipelineConfig(), None, bare.info.camera), bare, (), len(bare))
    rec.add(0, Update(0, 5.0, is_sample=True, pose=Pose.from_attitude(at, 0, 0, 0)), False)
    assert all(math.isnan(rec.rows[-1][f"true_wind_{k}"]) for k in "ned")
