"""Scenario schema: loading, validation before rendering, and clouds inside their truth boxes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.core.paths import REPO_CONFIGS
from skysense.sim import load_scenario, scenario_frame_times, scenario_world
from skysense.sim.clip import any_cloud_in_view


def test_paper_approach_matches_the_paper():
    s = load_scenario("paper-approach")
    assert (s.fps, s.size, s.fov_deg) == (10.0, (800, 600), (60.0, 45.0))
    sizes = sorted(tuple(c.size_m) for c in s.clouds)
    assert sizes == [(1000.0, 1000.0, 1300.0), (4000.0, 4000.0, 1000.0)]
    dist = np.linalg.norm(s.box_centers()[:, :2] - s.position(0.0)[:2], axis=1)
    assert np.all((dist > 14000) & (dist < 16000))
    cam = s.camera()
    assert cam.fov_deg == pytest.approx((60.0, 45.0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rendered_geometry_inside_truth_boxes(seed):
    s = load_scenario("paper-approach", seed=seed, evolution=1.0)
    world = scenario_world(s)
    for t in (0.0, 37.0, 95.0):
        centers, axes = world.blob_state(t)
        from skysense.sim.clouds import blob_half_extents

        ext = blob_half_extents(axes, world.blobs.yaw)
        for k, obj in enumerate(world.objects):
            sel = world.blobs.obj == k
            assert sel.sum() >= 6
            assert np.all(centers[sel] - ext[sel] >= np.asarray(obj.box_lo) - 1e-6)
            assert np.all(centers[sel] + ext[sel] <= np.asarray(obj.box_hi) + 1e-6)
        # the box is filled, not just respected: the blobs span most of it
        sel = world.blobs.obj == 0
        span = (centers[sel] + ext[sel]).max(0) - (centers[sel] - ext[sel]).min(0)
        assert np.all(span > 0.6 * (np.asarray(world.objects[0].box_hi) - world.objects[0].box_lo))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"speed_kt": -70}, "speed_kt must be > 0"),
        ({"clouds": []}, "at least one cloud"),
        ({"fov_deg": [180, 45]}, "fov_deg[0]"),
        ({"size": [20, 600]}, "at least 32x32"),
        ({"fps": 0}, "fps"),
        ({"end_distance_m": 20000}, "end_distance_m"),
        ({"clouds": [{"name": "a", "size_m": [100, -1, 100]}]}, "size_m must be positive"),
    ],
)
def test_impossible_scenarios_are_refused(override, message):
    with pytest.raises(ConfigError) as err:
        load_scenario("paper-approach", **override)
    assert message in str(err.value)
    assert "paper-approach.yaml" in str(err.value)


def test_unknown_key_names_the_key_and_file(tmp_path: Path):
    p = tmp_path / "bad.yaml"
    p.write_text("speed_knots: 70\nclouds: [{name: a, size_m: [100, 100, 100]}]\n")
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    assert "speed_knots" in str(err.value) and "bad.yaml" in str(err.value)
    assert "speed_kt" in str(err.value)  # did you mean


def test_unknown_scenario_name_lists_known():
    with pytest.raises(ConfigError, match="paper-approach"):
        load_scenario("no-such-scenario")


def test_every_shipped_scenario_loads():
    files = sorted((REPO_CONFIGS / "scenarios").glob("*.yaml"))
    assert files
    for f in files:
        assert load_scenario(f.stem).clouds


def test_frame_count_follows_speed_and_ends_when_clouds_leave_view():
    counts = {}
    for kt in (70, 250):
        s = load_scenario("paper-approach", speed_kt=kt, size=[160, 120])
        world = scenario_world(s)
        times = scenario_frame_times(s, lambda t, w=world, s=s: any_cloud_in_view(w, s, t))
        counts[kt] = len(times)
        assert any_cloud_in_view(world, s, float(times[-1]))
        assert not any_cloud_in_view(world, s, float(times[-1]) + 1.0 / s.fps)
    # same path, 250/70 times faster
    assert counts[70] / counts[250] == pytest.approx(250 / 70, rel=0.02)
    s = load_scenario("paper-approach", end_distance_m=5000.0)
    assert len(scenario_frame_times(s)) == int(10000 / s.speed_ms * 10) + 1
