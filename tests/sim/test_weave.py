"""The weaving flight path (sim.trajectory): a heading that swings in coordinated turns."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.geometry.frames import line_of_sight_angles
from skysense.geometry.geodesy import GeoOrigin
from skysense.geometry.pose import Pose
from skysense.sim import load_scenario, meta_rows
from skysense.sim.trajectory import Weave, along_cross_m, bank_deg, heading_offset_deg

WEAVE = Weave(amplitude_deg=10.0, period_s=60.0)


def test_no_weave_is_the_straight_line() -> None:
    t = np.array([-0.5, 0.0, 3.0, 100.0])
    np.testing.assert_allclose(along_cross_m(t, 36.0, Weave()), np.stack([36.0 * t, 0 * t], 1))


def test_bank_of_a_coordinated_turn_hand_worked() -> None:
    # at t = 0 the heading turns fastest: 10° · 2π / 60 s = 0.018277 rad/s; at 36 m/s
    # tan φ = 36 · 0.018277 / 9.80665 = 0.067094, φ = 3.838°; a quarter period on, no turn
    assert bank_deg(0.0, 36.0, WEAVE) == pytest.approx(3.838, abs=1e-3)
    assert bank_deg(15.0, 36.0, WEAVE) == pytest.approx(0.0, abs=1e-9)
    assert bank_deg(30.0, 36.0, WEAVE) == pytest.approx(-3.838, abs=1e-3)
    assert heading_offset_deg(15.0, WEAVE) == pytest.approx(10.0)


def test_the_path_is_flown_at_the_ground_speed_along_the_heading() -> None:
    s = load_scenario("paper-approach", speed_kt=70, weave={"amplitude_deg": 10, "period_s": 60})
    t = np.arange(0.0, 120.0, 0.5)
    dt = 1e-3
    vel = (s.position(t + dt) - s.position(t - dt)) / (2 * dt)  # (T, 3) NED
    np.testing.assert_allclose(np.linalg.norm(vel, axis=1), s.speed_ms, rtol=1e-4)
    yaw = np.array([s.attitude_deg(tk)[2] for tk in t])
    np.testing.assert_allclose(np.degrees(np.arctan2(vel[:, 1], vel[:, 0])), yaw, atol=0.01)
    # one full period brings the cross-track offset back and loses along-track progress:
    # the mean of cos(10° · sin) is J0(0.17453 rad) = 1 - x²/4 + x⁴/64 = 0.99240
    end = s.position(60.0)
    assert end[1] == pytest.approx(0.0, abs=0.05)
    assert end[0] / (60.0 * s.speed_ms) == pytest.approx(0.99241, abs=1e-4)
    # a stamp before t = 0 (a clock offset) follows the same path backwards
    np.testing.assert_allclose(s.position(-2.0), [-s.position(2.0)[0], s.position(2.0)[1], 0.0])


def test_the_metadata_carry_the_bank_and_the_swinging_heading() -> None:
    s = load_scenario("paper-approach", speed_kt=70, weave={"amplitude_deg": 10, "period_s": 60})
    rows = meta_rows(s, np.array([0.0, 15.0]))
    # 70 kt is 36.011 m/s: tan φ = 36.011 · 0.018277 / 9.80665 = 0.067114, φ = 3.840°
    assert rows[0]["roll"] == pytest.approx(3.840, abs=1e-3)
    assert rows[1]["yaw"] == pytest.approx(10.0, abs=1e-6)
    assert rows[1]["roll"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("weave", [{"amplitude_deg": 50}, {"amplitude_deg": 5, "period_s": 1}])
def test_impossible_weaves_are_refused(weave: dict) -> None:
    with pytest.raises(ConfigError, match="weave"):
        load_scenario("paper-approach", weave=weave)


def test_a_steady_camera_keeps_the_heading_while_the_aircraft_swings() -> None:
    # paper-approach flies north, level, with the camera level (pitch and tilt 0). A quarter
    # period in, the yaw is +10° and the wings are level, so a pan of -10° about the same
    # vertical axis cancels it exactly; at t = 7.5 s (yaw 7.07°, bank 2.71°) the pan turns
    # about the banked body axis and the optical axis rises 0.33° (sin 7.07° · sin 2.71° =
    # 0.00583 rad) but keeps its azimuth to 0.01°. The body-fixed camera swings with the yaw.
    weave = {"amplitude_deg": 10, "period_s": 60}
    steady = load_scenario("paper-approach", speed_kt=70, weave={**weave, "steady_camera": True})
    body = load_scenario("paper-approach", speed_kt=70, weave=weave)
    for t in (0.0, 15.0, 45.0):
        assert line_of_sight_angles(steady.pose(t).R_nc) == pytest.approx((0.0, 0.0), abs=1e-9)
    az, el = line_of_sight_angles(steady.pose(7.5).R_nc)
    assert az == pytest.approx(0.0, abs=0.01)
    assert el == pytest.approx(np.degrees(np.sin(np.radians(7.071)) * np.sin(np.radians(2.712))),
                               abs=0.01)
    assert line_of_sight_angles(body.pose(15.0).R_nc)[0] == pytest.approx(10.0)
    assert line_of_sight_angles(body.pose(45.0).R_nc)[0] == pytest.approx(-10.0)


def test_the_metadata_carry_the_steady_cameras_pan() -> None:
    # what a clip's reader rebuilds from meta.csv is the pose the frames were rendered from
    s = load_scenario("paper-approach", speed_kt=70,
                      weave={"amplitude_deg": 10, "period_s": 60, "steady_camera": True})
    rows = meta_rows(s, np.array([7.5, 15.0]))
    assert rows[1]["pan"] == pytest.approx(-10.0)
    assert rows[1]["yaw"] == pytest.approx(10.0)
    origin = GeoOrigin(s.origin.lat, s.origin.lon, s.origin.alt)
    for row, t in zip(rows, (7.5, 15.0), strict=True):
        np.testing.assert_allclose(Pose.from_meta(row, origin).R_nc, s.pose(t).R_nc, atol=1e-9)
    straight = meta_rows(load_scenario("paper-approach", speed_kt=70), np.array([15.0]))
    assert straight[0]["pan"] == 0.0
