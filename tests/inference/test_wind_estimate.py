"""Wind from feature tracks (issue 12 part 2): the joint (points, wind) solve and its filter.

Scenes are built here, no rendering: the camera of ``Camera.from_fov(800, 600, 60, 45)``
(fx = 692.8 px), an aircraft at 3 km altitude flying north at 128 m/s (250 kt) with the camera
looking ahead, sample frames every 0.39 s (50 m) or 1.56 s (200 m), cloud points 8–12 km ahead,
±3 km lateral, ±600 m vertical, projected with the true drift plus 0.1 px noise.

Tolerance of 0.3 m/s, by hand: a point at Z = 10 km whose image drifts by f·w·τ/Z over the
track's 10 views (Σ(τ−τ̄)² = 12.5 s² at 0.39 s) has its drift rate measured to
0.1 px / √12.5 s² = 0.028 px/s, i.e. 0.028 · Z / f = 0.4 m/s per point; 2000 points
bring that to ~0.01 m/s, and the depth uncertainty (each point's depth is measured from its
own parallax, ~6 % at 50 m) to ~0.05 m/s (the reported σ). 0.3 m/s is > 5σ of that and
well below the 3 m/s that spoils the depths near the focus of expansion.

In straight flight the along-track wind is not observable at all (module docstring): the
tests check the across component there and the full wind in a turn.
"""

from __future__ import annotations

import numpy as np
import pytest

from skysense.core.errors import ConfigError, ShapeError
from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.wind_estimate import (
    UNOBSERVED_SIGMA_MS,
    WindMeasurement,
    _project,
    _rows,
    measure_wind,
)
from skysense.inference.wind_filter import WindEstimateConfig, WindFilter

CAM = Camera.from_fov(800, 600, 60, 45)
K = CAM.K
SPEED = 128.0


def scene(
    wind: tuple[float, float, float],
    seed: int = 0,
    *,
    n_tracks: int = 10,
    n_points: int = 200,
    n_views: int = 10,
    dt: float = 0.39,
    noise_px: float = 0.1,
    turn_deg_s: float = 0.0,
    outliers: float = 0.0,
) -> tuple[list, float]:
    """Tracks ``(obs, R_cn, C, times)`` ending at t_now = 100 s, and t_now."""
    rng = np.random.default_rng(seed)
    w = np.asarray(wind, float)
    t_now, tracks = 100.0, []
    tau = dt * np.arange(n_views)[::-1]  # t_now − t_k, oldest first
    if turn_deg_s:
        om = np.radians(turn_deg_s)
        yaw = -om * tau  # heading 0 (north) now, turning right at om
        C = np.stack([SPEED / om * np.sin(yaw), SPEED / om * (1 - np.cos(yaw)), -3000 + 0 * tau], 1)
    else:
        yaw = 0 * tau
        C = np.stack([-SPEED * tau, 0 * tau, -3000 + 0 * tau], 1)
    R = np.stack(
        [Pose.from_attitude(c, 0, 0, np.degrees(y)).R_cn for c, y in zip(C, yaw, strict=True)]
    )
    for _ in range(n_tracks):
        X = np.stack(
            [
                rng.uniform(8000, 12000, n_points),
                rng.uniform(-3000, 3000, n_points),
                -3000 + rng.uniform(-600, 600, n_points),
            ],
            1,
        )
        rel = X[None] - w * tau[:, None, None] - C[:, None]  # the cloud drifts with the wind
        xc = np.einsum("vij,vnj->vni", R, rel)
        uv = (xc @ K.T)[..., :2] / xc[..., 2:3] + rng.normal(0, noise_px, (n_views, n_points, 2))
        bad = rng.random(n_points) < outliers
        uv[:, bad] = rng.uniform([0, 0], [800, 600], (n_views, int(bad.sum()), 2))
        tracks.append((uv, R, C, t_now - tau))
    return tracks, t_now


def across(wind: np.ndarray, truth: tuple[float, float, float]) -> float:
    """The horizontal component across the air-mass track ``v − w`` (the observable one)."""
    n = np.array([SPEED, 0, 0]) - np.asarray(truth)
    n = n / np.linalg.norm(n)
    return float(np.asarray(wind) @ np.array([-n[1], n[0], 0.0]))


def test_rows_by_hand() -> None:
    """One point 1 km north, cameras at −100 m (τ = 1 s) and 0 (τ = 0), wind 10 m/s east.

    A second ago the point was at (1000, −10, 0): from (−100, 0, 0) it is 1100 m ahead and
    10 m left, so u = cx − fx·10/1100 = 400 − 6.298 px, v = cy. The DLT rows vanish on
    ``X − C − w τ`` for the true wind; with w = 0 the u-row of view 1 gives z·Δu.
    """
    fx = K[0, 0]
    R = Pose.from_attitude(np.zeros(3), 0, 0, 0).R_cn
    uv = np.array([[[400 - fx * 10 / 1100, 300.0]], [[400.0, 300.0]]])  # (V, N, 2)
    s = {
        "M": np.broadcast_to((K @ R)[:, :, None, None], (3, 3, 1, 2)),
        "cam": np.array([[[-100.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]]]),
        "tau": np.array([[1.0, 0.0]]),
    }
    a = _rows(s["M"], uv.transpose(2, 1, 0))  # (3, 1, 4): u rows then v rows
    X, w = np.array([1000.0, 0, 0]), np.array([0.0, 10, 0])
    rel = X[:, None] - s["cam"][:, 0] - s["tau"][0] * w[:, None]  # (3, V)
    assert np.allclose(np.einsum("ir,ir->r", a[:, 0], np.concatenate([rel, rel], 1)), 0, atol=1e-9)
    rel0 = X[:, None] - s["cam"][:, 0]
    assert np.einsum("i,i->", a[:, 0, 0], rel0[:, 0]) == pytest.approx(1100 * (-fx * 10 / 1100))
    uv_hat, z = _project(s, X[:, None], w)
    assert uv_hat[0, 0, 0] == pytest.approx(400 - 6.2984, abs=1e-3) and z[0, 0] == 1100


def test_noise_free_turn_returns_the_truth() -> None:
    tracks, t = scene(
        (2.0, -4.0, 0.0), n_tracks=2, n_points=40, n_views=5, dt=1.56, noise_px=0.0, turn_deg_s=3.0
    )
    m = measure_wind(tracks, K, t, iterations=6)
    assert m is not None and m.n_unobserved == 0
    assert np.allclose(m.wind_ned, [2.0, -4.0, 0.0], atol=0.02)
    assert m.rms_px < 1e-3


@pytest.mark.parametrize("wind", [(0.0, 3.0, 0.0), (2.0, -4.0, 0.0)], ids=["cross", "mixed"])
@pytest.mark.parametrize("dt", [0.39, 1.56], ids=["50m", "200m"])
def test_straight_flight_recovers_the_cross_track_wind(
    wind: tuple[float, float, float], dt: float
) -> None:
    tracks, t = scene(wind, dt=dt)
    # Known weakness: Gauss–Newton has no step control, and at 50 m one of these scenes (the
    # cross wind) needs 8 steps (error 0.52 m/s after 3, 0.03 after 8; the others < 0.1 after 3).
    m = measure_wind(tracks, K, t, iterations=8 if dt < 1 else 3)
    assert m is not None and m.n_points >= 1990 and m.n_tracks == 10
    assert abs(across(m.wind_ned, wind) - across(np.asarray(wind), wind)) < 0.3
    assert abs(m.wind_ned[2]) < 0.1
    assert m.n_unobserved == 1  # the along-track part: left at the prior (0)
    assert m.sigma_ms[0] > 100 * m.sigma_ms[2]


def test_along_track_hold_keeps_the_given_value_and_reports_it_unobserved() -> None:
    """The pipeline's setting: in a turn, where the along-track wind would be observable,
    ``along_track_sigma_ms`` still holds it at the prior's wind (here 1 m/s north; the truth is
    2), the cross-track part is still measured, and the held direction is reported unobserved
    so that a filter keeps its own value there. A prior without covariance adds no
    information: with it the cross-track result is the same as with no prior at all."""
    wind = (2.0, -4.0, 0.0)
    tracks, t = scene(wind, turn_deg_s=3.0)
    held = measure_wind(
        tracks, K, t, along_track_sigma_ms=0.05, prior=(np.array([1.0, 0.0, 0.0]), None)
    )
    free = measure_wind(tracks, K, t, along_track_sigma_ms=0.05)
    assert held is not None and free is not None
    v = tracks[0][2][-1] - tracks[0][2][0]
    v_dir = v / np.linalg.norm(v)
    assert float(held.wind_ned @ v_dir) == pytest.approx(1.0 * v_dir[0], abs=0.1)
    assert float(free.wind_ned @ v_dir) == pytest.approx(0.0, abs=0.1)
    assert held.n_unobserved >= 1 and float(v_dir @ held.cov @ v_dir) > 1e5
    assert abs(across(held.wind_ned, wind) - across(np.asarray(wind), wind)) < 0.3


@pytest.mark.parametrize("wind", [(0.0, 3.0, 0.0), (2.0, -4.0, 0.0)], ids=["cross", "mixed"])
def test_turning_flight_recovers_the_horizontal_wind(wind: tuple[float, float, float]) -> None:
    tracks, t = scene(wind, dt=1.56, turn_deg_s=3.0)
    m = measure_wind(tracks, K, t)
    assert m is not None and m.n_unobserved == 0
    assert np.linalg.norm(m.wind_ned[:2] - np.asarray(wind)[:2]) < 0.3


def test_zero_wind() -> None:
    tracks, t = scene((0.0, 0.0, 0.0))
    m = measure_wind(tracks, K, t)
    assert m is not None and np.linalg.norm(m.wind_ned) < 0.2


def test_outliers_need_the_huber_weights() -> None:
    wind = (0.0, 3.0, 0.0)
    tracks, t = scene(wind, dt=1.56, outliers=0.1)
    robust = measure_wind(tracks, K, t)
    plain = measure_wind(tracks, K, t, huber_px=1e9)
    assert robust is not None and plain is not None
    assert abs(robust.wind_ned[1] - 3.0) < 0.3
    assert abs(plain.wind_ned[1] - 3.0) > 0.3  # the test can fail: least squares is pulled off


def test_covariance_is_largest_along_the_line_of_sight() -> None:
    """Looking and flying north: north (along the line of sight) is worse determined than east."""
    straight = measure_wind(scene((0.0, 3.0, 0.0))[0], K, 100.0)
    turn = measure_wind(scene((0.0, 3.0, 0.0), dt=0.39, turn_deg_s=3.0)[0], K, 100.0)
    assert straight is not None and turn is not None
    assert straight.cov[0, 0] == pytest.approx(UNOBSERVED_SIGMA_MS**2, rel=0.01)
    assert straight.cov[0, 0] > straight.cov[1, 1]
    assert turn.cov[0, 0] > 10 * turn.cov[1, 1]  # observable in the turn, but still the worst


def test_too_few_points_or_views_give_none() -> None:
    tracks, t = scene((0.0, 3.0, 0.0), n_tracks=1, n_points=10)
    assert measure_wind(tracks, K, t) is None
    tracks, t = scene((0.0, 3.0, 0.0), n_tracks=2, n_points=50, n_views=2)
    assert measure_wind(tracks, K, t) is None
    assert measure_wind([], K, t) is None


def test_bad_shapes_raise() -> None:
    (obs, R, C, times), t = scene((0.0, 0.0, 0.0), n_tracks=1, n_points=30)[0][0], 100.0
    with pytest.raises(ShapeError):
        measure_wind([(obs[:, :, :1], R, C, times)], K, t)
    with pytest.raises(ShapeError):
        measure_wind([(obs, R, C[:-1], times)], K, t)


def _measurement(wind: tuple[float, float, float], sigma: float) -> WindMeasurement:
    return WindMeasurement(np.asarray(wind, float), np.eye(3) * sigma**2, 100, 1, 0.1, 0)


def test_filter_converges_and_shrinks() -> None:
    f = WindFilter(prior_sigma_ms=5.0, process_sigma_ms_per_sqrt_s=0.05)
    truth = np.array([2.0, -4.0, 0.0])
    for k in range(20):
        tracks, t = scene(
            tuple(truth),
            seed=k,
            n_tracks=3,
            n_points=100,
            dt=1.56,
            turn_deg_s=3.0 if k % 2 else -3.0,
        )
        assert f.update(measure_wind(tracks, K, t), 10.0 * k)
    assert f.n_updates == 20 and f.n_rejected == 0
    assert np.linalg.norm(f.wind_ned[:2] - truth[:2]) < 0.2
    assert np.all(f.sigma_ms < 0.5)


def test_filter_gates_a_gross_measurement_and_is_deterministic() -> None:
    def run() -> WindFilter:
        f = WindFilter(prior_sigma_ms=5.0)
        for k in range(5):
            f.update(_measurement((0.0, 3.0, 0.0), 0.2), float(k))
        assert not f.update(_measurement((0.0, 30.0, 0.0), 0.2), 5.0)
        return f

    a, b = run(), run()
    assert a.n_rejected == 1 and a.n_updates == 5
    assert a.wind_ned[1] == pytest.approx(3.0, abs=0.05)
    assert np.array_equal(a.wind_ned, b.wind_ned) and np.array_equal(a.cov, b.cov)
    a.update(None, 100.0)  # time only: the covariance grows by q² Δt
    assert a.sigma_ms[0] > b.sigma_ms[0]


def test_filter_ignores_an_unobserved_direction() -> None:
    f = WindFilter(prior_wind_ned=(1.0, 0.0, 0.0), prior_sigma_ms=5.0)
    cov = np.diag([UNOBSERVED_SIGMA_MS**2, 0.01, 0.01])
    assert f.update(WindMeasurement(np.array([0.0, 3.0, 0.0]), cov, 100, 1, 0.1, 1), 0.0)
    assert f.wind_ned[0] == pytest.approx(1.0, abs=1e-3) and f.wind_ned[1] == pytest.approx(
        3.0, abs=0.01
    )


def test_config_defaults_and_validation() -> None:
    cfg = WindEstimateConfig()
    assert not cfg.enabled and cfg.min_views >= 3 and cfg.prior_sigma_ms == 5.0
    f = WindFilter.from_config(cfg, (0.0, 1.0, 0.0))
    assert np.allclose(f.sigma_ms, 5.0) and f.wind_ned[1] == 1.0
    for bad in (
        {"huber_px": 0.0},
        {"iterations": 0},
        {"min_views": 2},
        {"enabled": "yes"},
        {"vertical_sigma_ms": -1.0},
        {"gate_chi2": float("nan")},
        {"min_points": 2.5},
    ):
        with pytest.raises(ConfigError):
            WindEstimateConfig(**bad)
