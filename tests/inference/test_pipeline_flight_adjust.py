"""The pipeline's sliding-window adjustment (issue 12, ``configs/pipeline/default.yaml``) on
synthetic scenes: points pulled to the truth under attitude noise, and views between
adjustments corrected by the latest one. The scene is tests/inference/flight_scene.py's (see
there); test_pipeline_flight_wind.py has the wind estimate and the rest of default.yaml's
flight parts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flight_scene import Scene, drive, flight_config, make_pipeline, median_error  # conftest.py
from scipy.spatial.transform import Rotation


@pytest.fixture(scope="module")
def shaky() -> Scene:
    """Still air; the metadata's yaw and pitch carry 0.05° of white noise per frame."""
    return Scene.build(att_noise_deg=0.05, seed=1)


# --- 1. the sliding-window adjustment ------------------------------------------------------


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
        assert pipe.flight.prior_sigmas == (0.5, 0.05)  # nav_accuracy, the config sets none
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
    assert runs[True][0].flight.adjusted  # refined poses are held for the live tracks' views
    assert all(math.isnan(u.estimates["adjust_ms"]) for u in runs[False][1])
    assert not runs[False][0].flight.adjusted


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
    dR, dC = pipe.flight.correction
    assert np.degrees(np.linalg.norm(Rotation.from_matrix(dR).as_rotvec())) > 1e-4  # it moved
    tr = max(pipe.tracks, key=lambda t: t.n_views)
    for s_idx, ins, got in zip(tr.samples, tr.poses, pipe.flight.track_poses(tr), strict=True):
        if s_idx in pipe.flight.adjusted:
            assert got is pipe.flight.adjusted[s_idx]
        else:
            np.testing.assert_allclose(got.R_nc, dR @ ins.R_nc, atol=1e-12)
            np.testing.assert_allclose(got.C, ins.C + dC, atol=1e-9)
    assert any(s_idx not in pipe.flight.adjusted for s_idx in tr.samples)
