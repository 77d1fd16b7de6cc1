"""The pipeline's flight-condition parts (issue 12) on synthetic scenes: the online wind
estimate, the estimates' keys and the run's columns, bounded memory and the configuration of
``configs/pipeline/default.yaml`` (the flight preset of issue 12). The scene is
tests/inference/flight_scene.py's (see there); test_pipeline_flight_adjust.py has the
sliding-window adjustment.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from flight_scene import (  # registered by conftest.py
    DT_S,
    Scene,
    drive,
    flight_config,
    make_pipeline,
    median_error,
    meta_row,
)

from skysense.core.errors import ConfigError
from skysense.inference.config import load_pipeline_config
from skysense.inference.pipeline import ESTIMATE_KEYS


@pytest.fixture(scope="module")
def windy() -> Scene:
    """Clouds drifting east (across track) at 5 m/s while the camera flies north."""
    return Scene.build(wind_ned=(0.0, 5.0, 0.0))


# --- 1. the online wind estimate -----------------------------------------------------------


def test_estimated_cross_track_wind_is_found_and_removed(windy: Scene) -> None:
    """default.yaml with the adjustment off: after 14 sample frames (2.8 km, 22 s) the east wind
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


# --- 2. the estimates' keys and the run's columns ------------------------------------------


@pytest.mark.parametrize("name", ["paper", "default"])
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
    if name == "paper":
        assert all(math.isnan(v) for u in ups for v in u.estimates.values())
        return
    for u in ups:
        for k in ("wind_n_ms", "wind_e_ms", "wind_d_ms", "wind_sigma_ms", "wind_updates"):
            assert math.isfinite(u.estimates[k]), (u.sample_index, k)
        assert math.isnan(u.estimates["time_offset_s"])
    assert math.isnan(ups[0].estimates["adjust_ms"])
    assert all(math.isfinite(u.estimates["adjust_ms"]) for u in ups[1:])


@pytest.fixture(scope="module")
def sim_clip(approach_clip) -> Path:
    # 2.5 fps at 250 kt: 51 m between frames, a sample frame each at a 50 m baseline
    return approach_clip("320x240", 6)


WIND_COLUMNS = ("wind_n_ms", "wind_e_ms", "wind_d_ms", "wind_sigma_ms", "wind_updates", "wind_ms")


@pytest.mark.parametrize("name", ["paper", "default"])
def test_iterations_csv_has_the_wind_columns_filled_only_with_the_flight_parts(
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
    if name == "default":
        assert all(math.isfinite(v) for v in cells)
        # default.yaml adjusts at most every adjustment.min_interval_s: the first possible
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


# --- 3. bounded memory ---------------------------------------------------------------------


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
        assert set(pipe.flight.ins) <= used and set(pipe.flight.adjusted) <= used, i
        assert len(pipe.flight.ins) <= bound and len(pipe.flight.adjusted) <= bound
        assert len(pipe.tracks) <= cfg.tracking.max_tracks
    assert pipe.flight.adjusted  # the adjustment ran and its poses are kept for the live views
    assert math.isfinite(up.estimates["adjust_ms"]) and len(up.points) > 0


# --- 4. configuration ---------------------------------------------------------------------


def test_the_default_switches_both_flight_parts_on_and_the_paper_neither() -> None:
    cfg = load_pipeline_config("default")
    assert cfg.wind.estimate.enabled and cfg.adjustment.enabled
    paper = load_pipeline_config("paper")
    assert not paper.wind.estimate.enabled and not paper.adjustment.enabled


@pytest.mark.parametrize("name", ["flight", "flight.yaml"])
def test_the_old_flight_name_is_refused_naming_the_default(name: str) -> None:
    """issue 24: the flight preset became the default; its old name says so in one line."""
    with pytest.raises(ConfigError) as err:
        load_pipeline_config(name)
    text = str(err.value)
    assert "'flight' is now 'default'" in text and "--config default" in text
    assert "\n" not in text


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
        load_pipeline_config("default", override)
