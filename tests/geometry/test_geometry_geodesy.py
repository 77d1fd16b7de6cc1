"""Geodetic <-> ECEF <-> NED round trips agree with pymap3d to 1 mm."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from skysense.geometry import (
    GeoOrigin,
    Pose,
    ecef_to_geodetic,
    ecef_to_ned,
    geodetic_to_ecef,
    geodetic_to_ned,
    ned_to_ecef,
    ned_to_geodetic,
)

ORIGIN = GeoOrigin(47.95, 11.60, 1500.0)


def test_ned_round_trip_within_a_millimetre() -> None:
    rng = np.random.default_rng(3)
    ned = rng.uniform([-20000, -20000, -3000], [20000, 20000, 1500], size=(50, 3))
    lat, lon, alt = ned_to_geodetic(ned, ORIGIN)
    back = geodetic_to_ned(lat, lon, alt, ORIGIN)
    assert np.max(np.abs(back - ned)) < 1e-3


def test_ecef_round_trip_and_agreement_with_pymap3d() -> None:
    lat, lon, alt = 48.1, 11.7, 2100.0
    ecef = geodetic_to_ecef(lat, lon, alt)
    ref = np.array(pymap3d.geodetic2ecef(lat, lon, alt))
    assert np.max(np.abs(ecef - ref)) < 1e-3
    lat2, lon2, alt2 = ecef_to_geodetic(ecef)
    assert abs(lat2 - lat) < 1e-9 and abs(lon2 - lon) < 1e-9 and abs(alt2 - alt) < 1e-3
    ned = ecef_to_ned(ecef, ORIGIN)
    assert np.max(np.abs(ned_to_ecef(ned, ORIGIN) - ecef)) < 1e-3
    assert np.max(np.abs(ned - geodetic_to_ned(lat, lon, alt, ORIGIN))) < 1e-3


def test_north_is_north_and_up_is_negative_down() -> None:
    n = geodetic_to_ned(ORIGIN.lat + 0.01, ORIGIN.lon, ORIGIN.alt, ORIGIN)
    assert n[0] == pytest.approx(1112.0, rel=0.01) and abs(n[1]) < 1.0
    up = geodetic_to_ned(ORIGIN.lat, ORIGIN.lon, ORIGIN.alt + 100.0, ORIGIN)
    assert up[2] == pytest.approx(-100.0, abs=0.01)


def test_pose_from_meta_uses_geodetic_position() -> None:
    lat, lon, alt = ned_to_geodetic(np.array([1000.0, -500.0, -200.0]), ORIGIN)
    meta = {
        "lat": lat,
        "lon": lon,
        "alt": alt,
        "roll": 0,
        "pitch": 0,
        "yaw": 90,
        "pan": 0,
        "tilt": 0,
        "gimbal_roll": 0,
    }
    pose = Pose.from_meta(meta, ORIGIN)
    np.testing.assert_allclose(pose.C, [1000.0, -500.0, -200.0], atol=1e-3)
    np.testing.assert_allclose(pose.optical_axis, [0, 1, 0], atol=1e-12)
