"""The sliding-window bundle adjustment on synthetic windows: recovery, priors, robustness.

Every scene is built here: the camera of ``Camera.from_fov(800, 600, 60, 45)`` on an aircraft
flying north at 128 m/s (10 sample frames 1.56 s = 200 m, or 0.39 s = 50 m apart), looking
north (``Pose.from_attitude(C, 0, 0, 0)``: camera z = NED north, x = east, y = down), and 3–5
tracks starting at different views whose cloud points lie 6–12 km ahead of the last view,
±3 km to the side and 0–2 km above. Pixels carry 0.1 px of noise.

Attitude errors are scored on the rotations *relative to each other*: the common rotation of
the whole window is a gauge (the pixels cannot see it: turn every camera and every cloud point
together about the window's centre, and over 10 km of range the 1 km of camera positions move
by centimetres), so only the attitude priors hold it, at about sigma / sqrt(W). ``_rel_deg``
removes the mean error rotation of the window and returns the RMS of what is left.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize._numdiff import approx_derivative
from scipy.spatial.transform import Rotation

from skysense.core.errors import ConfigError, ShapeError
from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.adjustment import adjust_window, ins_rates
from skysense.inference.adjustment_problem import _Problem, left_jacobian
from skysense.inference.triangulation import refine_points, triangulate_dlt

CAM = Camera.from_fov(800, 600, 60, 45)
K = CAM.K
SPEED = 128.0


def _trajectory(times: np.ndarray, weave_deg: float = 0.0, period_s: float = 10.0):
    """Poses at ``times`` of an aircraft flying north, heading ψ = A sin(2π t / T) (deg).

    Returns R_nc (T, 3, 3), C (T, 3), velocity (T, 3) and the NED-side rate (T, 3) rad/s.
    """
    fine = np.linspace(-5.0, times.max() + 5.0, 40001)
    psi = np.radians(weave_deg) * np.sin(2 * np.pi * fine / period_s)
    vel = SPEED * np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=1)
    pos = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:, 0] + vel[:-1, 0]) * np.diff(fine))])
    east = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:, 1] + vel[:-1, 1]) * np.diff(fine))])
    C = np.stack([np.interp(times, fine, pos), np.interp(times, fine, east)], 1)
    C = np.concatenate([C, np.full((len(times), 1), -1000.0)], axis=1)
    yaw = weave_deg * np.sin(2 * np.pi * times / period_s)
    rate = np.radians(weave_deg) * 2 * np.pi / period_s * np.cos(2 * np.pi * times / period_s)
    R = np.stack([Pose.from_attitude(c, 0, 0, y).R_nc for c, y in zip(C, yaw, strict=True)])
    v = SPEED * np.stack([np.cos(np.radians(yaw)), np.sin(np.radians(yaw)), 0 * yaw], axis=1)
    return R, C, v, np.stack([0 * rate, 0 * rate, rate], axis=1)


def _project(R: np.ndarray, C: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (V, N, 2) and depths (V, N) of NED points X (N, 3) in cameras (V, ...)."""
    xc = np.einsum("vji,vnj->vni", R, X[None] - C[:, None])
    h = xc @ K.T
    return h[..., :2] / h[..., 2:], xc[..., 2]


def _scene(seed: int, baseline: float = 200.0, n_tracks: int = 5, n_points: int = 60, **traj):
    """Times, true R (W, 3, 3), C (W, 3), tracks (view_index, obs) and true points per track."""
    rng = np.random.default_rng(seed)
    times = np.arange(10) * baseline / SPEED
    R, C, _, _ = _trajectory(times, **traj)
    tracks, truth = [], []
    for start in np.linspace(0, 7, n_tracks).astype(int):
        vi = np.arange(start, 10)
        X = C[-1] + np.stack(
            [
                rng.uniform(6000, 12000, n_points),
                rng.uniform(-3000, 3000, n_points),
                rng.uniform(-2000, 0, n_points),
            ],
            axis=1,
        )
        uv, z = _project(R[vi], C[vi], X)
        ok = np.all((z > 0) & (uv > 5).all(2) & (uv < [795, 595]).all(2), axis=0)
        tracks.append((vi, uv[:, ok] + rng.normal(0, 0.1, uv[:, ok].shape)))
        truth.append(X[ok])
    return times, R, C, tracks, truth


def _ins(seed: int, R: np.ndarray, C: np.ndarray, att_deg: float = 0.1, pos_m: float = 1.0):
    """INS poses: random per-view attitude errors (deg, per axis) and position errors (m)."""
    rng = np.random.default_rng(seed + 100)
    E = Rotation.from_rotvec(rng.normal(0, np.radians(att_deg), (len(R), 3))).as_matrix()
    return E @ R, C + rng.normal(0, pos_m, C.shape)


def _rel_deg(R_est: np.ndarray, R_true: np.ndarray) -> float:
    """RMS attitude error (deg) after removing the window's mean error rotation (the gauge)."""
    E = Rotation.from_matrix(R_est @ R_true.transpose(0, 2, 1))
    return float(np.degrees(np.sqrt(np.mean((E * E.mean().inv()).magnitude() ** 2))))


def _median_range_error(R: np.ndarray, C: np.ndarray, tracks: list, truth: list) -> float:
    """Re-triangulate every point of every track with poses (R, C): median |range error| (m)."""
    errs = []
    for (vi, obs), X in zip(tracks, truth, strict=True):
        c0 = C[vi].mean(axis=0)
        t = -np.einsum("vji,vj->vi", R[vi], C[vi] - c0)
        P = K[None] @ np.concatenate([R[vi].transpose(0, 2, 1), t[:, :, None]], axis=2)
        Xe = refine_points(P, obs, triangulate_dlt(P, obs)) + c0
        errs.append(np.linalg.norm(Xe - C[-1], axis=1) - np.linalg.norm(X - C[-1], axis=1))
    return float(np.median(np.abs(np.concatenate(errs))))


def _angle_deg(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.degrees(Rotation.from_matrix(A @ B.transpose(0, 2, 1)).magnitude())


@pytest.mark.parametrize("baseline", [200.0, 50.0], ids=["200m", "50m"])
def test_recovers_relative_attitude_and_depth(baseline: float) -> None:
    """0.1° per view and axis (seeded) -> under 0.02° relative; the depths follow.

    At 800 px over 60° a pixel is 0.075°, so 0.1° is 1.3 px of disagreement between views,
    which over a 200 m baseline at 10 km moves a point's range by hundreds of metres. The
    pixels are weighted by their true noise (0.1 px): weighted as 1 px against the priors,
    the same window ends at 0.021° instead of 0.006°.
    """
    times, R, C, tracks, truth = _scene(1, baseline)
    R_ins, C_ins = _ins(1, R, C)
    kw = dict(position_sigma_m=1.0, attitude_sigma_deg=0.1, pixel_sigma_px=0.1)
    res = adjust_window(R_ins, C_ins, times, tracks, K, **kw)
    before, after = _rel_deg(R_ins, R), _rel_deg(res.R_nc, R)
    assert before > 0.08 and after < 0.02
    r_before = _median_range_error(R_ins, C_ins, tracks, truth)
    r_after = _median_range_error(res.R_nc, res.C, tracks, truth)
    assert r_after < 0.35 * r_before
    assert res.cost_final < 0.1 * res.cost_initial
    assert res.n_points == 5 * 40 and len(res.points) == 5
    assert np.isnan(res.points[0]).any() and res.points[0].shape == truth[0].shape


def test_exact_poses_and_pixels_change_nothing() -> None:
    times, R, C, noisy, truth = _scene(2)
    tracks = [(vi, _project(R[vi], C[vi], X)[0]) for (vi, _), X in zip(noisy, truth, strict=True)]
    res = adjust_window(R, C, times, tracks, K, position_sigma_m=1.0, attitude_sigma_deg=0.1)
    assert np.radians(_angle_deg(res.R_nc, R)).max() < 1e-6
    assert np.abs(res.C - C).max() < 1e-4
    for X_true, X in zip(truth, res.points, strict=True):
        ok = np.isfinite(X[:, 0])
        assert ok.sum() == min(40, len(X)) and np.abs(X[ok] - X_true[ok]).max() < 1e-2


def test_priors_hold_the_poses_without_image_information() -> None:
    """No tracks: exactly the INS poses. One point in two views: one epipolar equation
    against 12 pose unknowns, so the poses barely move from 0.1° errors."""
    times, R, C, tracks, _ = _scene(3)
    R_ins, C_ins = _ins(3, R, C)
    res = adjust_window(R_ins, C_ins, times, [], K, position_sigma_m=1.0, attitude_sigma_deg=0.1)
    assert np.array_equal(res.R_nc, R_ins) and np.array_equal(res.C, C_ins)
    assert res.n_points == 0 and res.iterations == 0 and res.time_offset_s == 0.0
    vi, obs = tracks[0]
    one = [(vi[-2:], obs[-2:, :1])]
    res = adjust_window(R_ins, C_ins, times, one, K, position_sigma_m=1.0, attitude_sigma_deg=0.1)
    assert res.n_points == 1 and res.n_observations == 2
    assert _angle_deg(res.R_nc, R_ins).max() < 0.025 and _rel_deg(res.R_nc, R) > 0.1
    assert np.abs(res.C - C_ins).max() < 0.01


def test_attitude_sigma_sets_how_far_the_poses_move() -> None:
    """A tiny sigma pins the views to the INS, 0.01° (a tenth of the planted errors) lets
    them half-way, a huge one leaves them to the pixels. Measured relative to each other: with
    a huge sigma the common rotation is free and where it ends is arbitrary."""
    times, R, C, tracks, _ = _scene(4)
    R_ins, C_ins = _ins(4, R, C)
    moved, err = {}, {}
    for sigma in (1e-4, 0.01, 10.0):
        res = adjust_window(
            R_ins, C_ins, times, tracks, K, position_sigma_m=1.0, attitude_sigma_deg=sigma
        )
        moved[sigma], err[sigma] = _rel_deg(res.R_nc, R_ins), _rel_deg(res.R_nc, R)
    assert moved[1e-4] < 1e-3 and 0.02 < moved[0.01] < 0.8 * moved[10.0]
    assert err[1e-4] > 0.1 and err[10.0] < 0.02 < err[0.01]


def test_robust_loss_shrugs_off_gross_outliers() -> None:
    """10 % of the observations moved 10–40 px: Huber still recovers, squares do not."""
    times, R, C, tracks, _ = _scene(5)
    R_ins, C_ins = _ins(5, R, C)
    rng = np.random.default_rng(5)
    bad = []
    for vi, obs in tracks:
        obs = obs.copy()
        hit = rng.random(obs.shape[:2]) < 0.1
        ang = rng.uniform(0, 2 * np.pi, hit.sum())
        obs[hit] += rng.uniform(10, 40, hit.sum())[:, None] * np.stack(
            [np.cos(ang), np.sin(ang)], 1
        )
        bad.append((vi, obs))
    kw = dict(position_sigma_m=1.0, attitude_sigma_deg=0.1)
    huber = adjust_window(R_ins, C_ins, times, bad, K, loss="huber", **kw)
    soft = adjust_window(R_ins, C_ins, times, bad, K, loss="soft_l1", **kw)
    plain = adjust_window(R_ins, C_ins, times, bad, K, loss="linear", **kw)
    assert _rel_deg(huber.R_nc, R) < 0.02 and _rel_deg(soft.R_nc, R) < 0.02
    assert _rel_deg(plain.R_nc, R) > 0.04


@pytest.mark.parametrize("baseline,rates", [(200.0, "passed"), (50.0, "differences")])
def test_time_offset_is_recovered(baseline: float, rates: str) -> None:
    """Heading weaving ±5° (period 10.5 s, up to 3°/s), metadata 0.1 s late.

    The INS pose stamped t_k is the true pose at t_k + 0.1 s: up to 0.3° of yaw and 12.8 m
    along track off. A *constant* rate would turn and shift every view alike, which is the
    gauge again; the weave makes the error differ between views, so δ can be seen. At 200 m
    the rates are passed (finite differences over 3 s of a 10 s weave underestimate them by
    14 %); at 50 m they come from the INS poses' differences.
    """
    delta, weave = 0.1, dict(weave_deg=5.0, period_s=10.47)
    times, R, _, tracks, _ = _scene(6, baseline, **weave)
    R_m, C_m, v_m, w_m = _trajectory(times + delta, **weave)
    R_ins, C_ins = _ins(6, R_m, C_m, att_deg=0.02, pos_m=0.5)
    kw = dict(position_sigma_m=1.0, attitude_sigma_deg=0.05, estimate_time_offset=True)
    if rates == "passed":
        kw.update(velocities_ned=v_m, angular_rates_ned=w_m)
    res = adjust_window(R_ins, C_ins, times, tracks, K, **kw)
    assert abs(res.time_offset_s - delta) < 0.02
    assert _rel_deg(res.R_nc, R) < 0.02 < _rel_deg(R_ins, R)
    fixed = adjust_window(
        R_ins, C_ins, times, tracks, K, position_sigma_m=1.0, attitude_sigma_deg=0.05
    )
    assert fixed.time_offset_s == 0.0 and _rel_deg(fixed.R_nc, R) > _rel_deg(res.R_nc, R)


def test_wind_holds_drifting_clouds_still() -> None:
    """Clouds drift 15 m/s east: with the wind given, exact poses stay put and the points
    come back where they are at the last view's time; without it the pixels disagree."""
    wind = np.array([0.0, 15.0, 0.0])
    times, R, C, noisy, truth = _scene(7)
    tracks = []
    for (vi, _), X in zip(noisy, truth, strict=True):
        uv = [
            _project(R[k : k + 1], C[k : k + 1], X + wind * (times[k] - times[-1]))[0][0]
            for k in vi
        ]
        tracks.append((vi, np.stack(uv)))
    kw = dict(position_sigma_m=1.0, attitude_sigma_deg=0.1)
    res = adjust_window(R, C, times, tracks, K, wind_ned=wind, **kw)
    assert np.radians(_angle_deg(res.R_nc, R)).max() < 1e-6 and np.abs(res.C - C).max() < 1e-4
    X, X_true = res.points[0], truth[0]
    ok = np.isfinite(X[:, 0])
    assert np.abs(X[ok] - X_true[ok]).max() < 0.05
    still = adjust_window(R, C, times, tracks, K, **kw)
    assert still.cost_initial > 100 * max(res.cost_initial, 1e-12)


def test_jacobian_matches_finite_differences() -> None:
    """The analytic, whitened sparse Jacobian against scipy's central differences, δ included,
    at a point away from x0 (non-zero rotations, offset and δ, rates not zero)."""
    times, R, C, tracks, _ = _scene(8, 200.0, n_tracks=2, n_points=4, weave_deg=5.0)
    c = C - C.mean(axis=0)
    rng = np.random.default_rng(8)
    v, w = ins_rates(R, C, times)
    view = np.concatenate([np.repeat(vi, obs.shape[1]) for vi, obs in tracks])
    n = [obs.shape[1] for _, obs in tracks]
    point = np.concatenate(
        [
            b + np.tile(np.arange(k), len(vi))
            for b, k, (vi, _) in zip(np.cumsum([0, *n[:-1]]), n, tracks, strict=True)
        ]
    )
    uv = np.concatenate([obs.reshape(-1, 2) for _, obs in tracks])
    q0 = np.stack(
        [
            rng.uniform(-0.3, 0.3, sum(n)),
            rng.uniform(-0.2, 0.1, sum(n)),
            1.0 / rng.uniform(6000, 12000, sum(n)),
        ],
        axis=1,
    )
    prior_w = np.r_[np.tile([1e3, 1e3, 1e3, 1.0, 1.0, 1.0], 10), 10.0]
    prob = _Problem(R, c, K, (v, w), (view, point, uv), q0, R[-1], prior_w, True)
    z = rng.normal(0, 0.5, len(prob.x0))
    J = prob.jacobian(z).toarray()
    J_num = approx_derivative(prob.residuals, z, method="3-point")
    assert np.abs(J - J_num).max() < 1e-6 * np.abs(J_num).max()


def test_rates_and_left_jacobian_by_hand() -> None:
    """A 3°/s yaw is ω = (0, 0, 0.05236) rad/s about NED down; J_l(0) = I and, for φ about z
    by θ, J_l maps z to z (the axis is fixed) and x to (sin θ / θ, (1 − cos θ) / θ, 0)."""
    t = np.arange(5) * 0.5
    R = np.stack([Pose.from_attitude(np.zeros(3), 0, 0, 3.0 * tk).R_nc for tk in t])
    C = np.stack([[128.0 * tk, 0.0, 0.0] for tk in t])
    v, w = ins_rates(R, C, t)
    np.testing.assert_allclose(w, [[0, 0, np.radians(3.0)]] * 5, atol=1e-12)
    np.testing.assert_allclose(v, [[128.0, 0, 0]] * 5, atol=1e-9)
    th = 0.5
    J = left_jacobian(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, th]]))
    np.testing.assert_allclose(J[0], np.eye(3))
    np.testing.assert_allclose(J[1] @ [0, 0, 1], [0, 0, 1])
    np.testing.assert_allclose(J[1] @ [1, 0, 0], [np.sin(th) / th, (1 - np.cos(th)) / th, 0])


def test_bad_inputs_are_named() -> None:
    times, R, C, tracks, _ = _scene(9, n_tracks=3, n_points=10)
    kw = dict(position_sigma_m=1.0, attitude_sigma_deg=0.1)
    with pytest.raises(ValueError, match="R_nc"):
        adjust_window(R[:, :2], C, times, tracks, K, **kw)
    with pytest.raises(ValueError, match="C"):
        adjust_window(R, C[:5], times, tracks, K, **kw)
    with pytest.raises(ShapeError, match=r"tracks\[1\].obs"):
        adjust_window(R, C, times, [tracks[0], (tracks[1][0][1:], tracks[1][1])], K, **kw)
    with pytest.raises(ShapeError, match="K"):
        adjust_window(R, C, times, tracks, K[:2], **kw)
    with pytest.raises(ShapeError, match="angular_rates_ned"):
        adjust_window(R, C, times, tracks, K, angular_rates_ned=np.zeros(3), **kw)
    with pytest.raises(ConfigError, match="view_index"):
        adjust_window(R, C, times, [(tracks[0][0] + 5, tracks[0][1])], K, **kw)
    with pytest.raises(ConfigError, match="attitude_sigma_deg"):
        adjust_window(R, C, times, tracks, K, position_sigma_m=1.0, attitude_sigma_deg=0.0)
    with pytest.raises(ConfigError, match="loss"):
        adjust_window(R, C, times, tracks, K, loss="cauchy", **kw)
