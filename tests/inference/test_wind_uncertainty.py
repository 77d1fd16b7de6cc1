"""The wind filter's honest sigma and the gate on the range error it predicts (issue 24).

Hand-worked values: the innovation scaling of ``WindFilter``, the cross-track sigma that
``FlightConditions`` reports, and which points ``range_error_held`` holds back.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.config import load_pipeline_config
from skysense.inference.flight import FlightConditions
from skysense.inference.triangulation import range_error_held
from skysense.inference.wind_estimate import UNOBSERVED_SIGMA_MS, WindMeasurement
from skysense.inference.wind_filter import WindEstimateConfig, WindFilter


def _straight_north(wind_e: float, sigma_e: float = 1.0) -> WindMeasurement:
    """A straight-north measurement: north unobserved, east and (held) down measured."""
    cov = np.diag([UNOBSERVED_SIGMA_MS**2, sigma_e**2, 0.05**2])
    return WindMeasurement(np.array([0.0, wind_e, 0.0]), cov, 100, 5, 0.3, 1)


def test_innovation_scale_by_hand() -> None:
    # prior 0 ± 1 per axis, no process noise; a measurement 4 ± 1 east.
    # off: S_E = 2, gain 1/2 -> x_E = 2, P_E = 1/2.
    off = WindFilter(prior_sigma_ms=1.0, process_sigma_ms_per_sqrt_s=0.0)
    assert off.update(_straight_north(4.0), 0.0)
    assert off.wind_ned[1] == pytest.approx(2.0)
    assert off.cov[1, 1] == pytest.approx(0.5)
    # on, n = 2: horizontal d² = 4² / 2 (+ ~0 north) over 1 observed direction = 8;
    # scale 1 + (8 − 1) / 2 = 4.5, so R_E = 4.5, S_E = 5.5, x_E = 4 / 5.5, P_E = 4.5 / 5.5.
    on = WindFilter(prior_sigma_ms=1.0, process_sigma_ms_per_sqrt_s=0.0,
                    innovation_samples=2.0)
    assert on.update(_straight_north(4.0), 0.0)
    assert on.innovation_scale == pytest.approx(4.5, rel=1e-5)
    assert on.wind_ned[1] == pytest.approx(4.0 / 5.5, rel=1e-5)
    assert on.cov[1, 1] == pytest.approx(4.5 / 5.5, rel=1e-5)
    # the excess of y² over its predicted covariance, east only (north is unobserved):
    # (4² − 2) / 2 = 7 on top of P in error_cov; P alone says 0.82 of an error of 3.27 m/s
    np.testing.assert_allclose(on.error_cov[1, 1], 4.5 / 5.5 + 7.0, rtol=1e-5)
    np.testing.assert_allclose(on.error_cov[0, 0], on.cov[0, 0])
    np.testing.assert_allclose(off.error_cov, off.cov)


def test_innovation_scale_leaves_consistent_measurements_alone() -> None:
    # innovations inside their covariance average below 1: the covariance is not shrunk
    on = WindFilter(prior_sigma_ms=1.0, process_sigma_ms_per_sqrt_s=0.0,
                    innovation_samples=3.0)
    off = WindFilter(prior_sigma_ms=1.0, process_sigma_ms_per_sqrt_s=0.0)
    for k, w in enumerate([0.3, -0.2, 0.1, 0.0]):
        on.update(_straight_north(w), float(k))
        off.update(_straight_north(w), float(k))
    assert on.innovation_scale < 1.0
    np.testing.assert_allclose(on.wind_ned, off.wind_ned)
    np.testing.assert_allclose(on.cov, off.cov)
    np.testing.assert_allclose(on.error_cov, on.cov)


def test_innovation_scale_config() -> None:
    cfg = WindEstimateConfig(enabled=True, innovation_samples=3.0)
    assert WindFilter.from_config(cfg)._innov_n == 3.0
    with pytest.raises(ConfigError, match="innovation_samples"):
        WindEstimateConfig(innovation_samples=-1.0)


def _flight(direction_ne: tuple[float, float]) -> FlightConditions:
    cfg = load_pipeline_config("default", {"wind.estimate.enabled": True})
    fc = FlightConditions(cfg, Camera.from_fov(800, 600, 60.0, 45.0))
    d = np.array([direction_ne[0], direction_ne[1], 0.0])
    fc.record(0, Pose(np.eye(3), np.zeros(3)), 0.0)
    fc.record(1, Pose(np.eye(3), 200.0 * d), 1.6)
    fc.wind_filter._P = np.diag([25.0, 1.0, 0.01])  # 5 m/s north, 1 m/s east
    return fc


def test_cross_track_sigma_by_hand() -> None:
    # flying north the cross-track axis is east (1 m/s); flying east it is north (5 m/s);
    # flying north-east c = (−1, 1)/√2 and cᵀPc = (25 + 1) / 2 = 13
    assert _flight((1.0, 0.0)).wind_cross_sigma_ms() == pytest.approx(1.0)
    assert _flight((0.0, 1.0)).wind_cross_sigma_ms() == pytest.approx(5.0)
    s2 = 1 / math.sqrt(2)
    assert _flight((s2, s2)).wind_cross_sigma_ms() == pytest.approx(math.sqrt(13.0))
    off = FlightConditions(load_pipeline_config("paper"), Camera.from_fov(800, 600, 60.0))
    assert off.wind_cross_sigma_ms() == 0.0


def test_range_error_held_by_hand() -> None:
    speed = np.array([5.0, 10.0, 15.0, 20.0, np.inf])
    # the wind's sigma 1 m/s at 10 %: held where the cross speed is below 10 m/s (strictly)
    np.testing.assert_array_equal(range_error_held(speed, 0.0, 0.1, 1.0, 0.1),
                                  [True, False, False, False, False])
    # with the drift gate (1.5 m/s at 10 %: below 15 m/s) either holds
    np.testing.assert_array_equal(range_error_held(speed, 1.5, 0.1, 1.0, 0.1),
                                  [True, True, False, False, False])
    # off: no bound, or no sigma
    assert not range_error_held(speed, 0.0, 0.1, 1.0, None).any()
    assert not range_error_held(speed, 0.0, 0.1, 0.0, 0.1).any()


def test_max_wind_range_error_is_checked() -> None:
    assert load_pipeline_config("paper").triangulation.max_wind_range_error is None
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ConfigError, match="max_wind_range_error"):
            load_pipeline_config("default", {"triangulation.max_wind_range_error": bad})
