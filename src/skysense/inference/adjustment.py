"""Sliding-window bundle adjustment of the last W sample frames with INS priors (issue 12).

Clouds 5–15 km away seen over a 50–200 m baseline: 0.05° of attitude noise (0.7 px) already
ruins the depth. The poses of the window and the points of every track are therefore refined
together (Triggs et al., *Bundle Adjustment — A Modern Synthesis*, 2000), with the INS poses as
Gaussian priors of the stated accuracy, a robust loss on the pixel residuals (a gross mismatch
costs linearly, it is not cut) and, optionally, one time offset δ shared by the window between
image and metadata: the true pose at image time t_k is the INS pose at t_k − δ, to first order
``C_k − v_k δ`` and ``Exp(−ω_k δ) R_k`` (v, ω in NED, from the INS poses' finite differences).

Parameters: per view a rotation vector φ_k (NED side, ``R = Exp(φ) Exp(−ωδ) R_ins``) and a
centre offset; δ; per point (α, β, ρ), a bearing and inverse depth in a local NED frame centred
on the mean camera centre (see ``adjustment_problem``). Residuals: pixels over their sigma, then the
priors over theirs. The Jacobian is analytic and sparse (10 non-zeros per pixel row), built
for all observations at once; the solver works in block-whitened variables.

Solver: ``scipy.optimize.least_squares`` (trf, LSMR on the sparse Jacobian), the robust loss a
callable applied to the pixel rows only (the built-in losses would robustify the priors too).
GTSAM 4.3 (projection factors with a Huber noise model, Pose3 priors, Levenberg–Marquardt)
was measured against it on the same windows and points (``benchmarks/bench_adjustment.py``,
whose docstring has the table; W = 5 and 10, 50 and 200 m, 10 tracks of 40 points): equal
accuracy at 200 m (relative attitude 0.08–0.09° -> 0.008–0.011° for both, median range error
cut ~4×); at 50 m GTSAM's LM (points in x, y, z) takes 13–17 iterations and stops less
converged (0.010–0.012° against 0.008°), trf 5. scipy is 1.5–3× faster (W = 10: median 35–60 ms
against 60–150 ms on one shared core; GTSAM's graph building is only ~12 ms of that), is already
a runtime dependency and carries the time offset, for which GTSAM would need a custom factor.
So the runtime uses scipy; GTSAM stays a dev-only comparison.

The common rotation of the whole window is a gauge the pixels cannot see (the clouds turn with
it); only the attitude priors hold it. Relative attitudes, and with them the depths, are what
the adjustment improves.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from skysense.core.checks import check_range, check_shape
from skysense.core.errors import ConfigError
from skysense.inference.adjustment_problem import _Problem, _robust_loss
from skysense.inference.triangulation import refine_points, triangulate_dlt

Track = tuple[np.ndarray, np.ndarray]
#: Stop once an iteration lowers the cost by under 0.1 %: at the noise floor (cost ≈ m / 2 for m
#: residuals) that is far inside the cost's own spread (√(m / 2)), and it saves 1–2 LSMR solves.
FTOL = 1e-3
#: LSMR to 1e-3 only (an inexact Newton step; the next iteration corrects it): a quarter faster
#: on the benchmark's windows at the same accuracy.
TR_OPTIONS: dict = {"atol": 1e-3, "btol": 1e-3}
LOSSES = ("huber", "soft_l1", "linear")


@dataclass(frozen=True)
class AdjustmentResult:
    """The refined window.

    Attributes:
        R_nc: (W, 3, 3) refined camera -> NED rotations at the image times.
        C: (W, 3) refined camera centres, NED metres (ground frame, not the air mass).
        time_offset_s: the estimated δ (0 unless ``estimate_time_offset``).
        points: per track (N_i, 3) refined points, NED metres (at ``t_now`` in the air-mass
            frame when a wind is given); NaN for points left out of the adjustment.
        cost_initial: half the summed (robust) squared whitened residuals (pixels over
            ``pixel_sigma_px``, priors over their sigmas) at the INS poses.
        cost_final: the same at the solution.
        n_points: points adjusted.
        n_observations: pixel observations used.
        iterations: residual evaluations of the solver.
        ms: wall time of the call.
    """

    R_nc: np.ndarray
    C: np.ndarray
    time_offset_s: float
    points: list[np.ndarray]
    cost_initial: float
    cost_final: float
    n_points: int
    n_observations: int
    iterations: int
    ms: float


def ins_rates(R_nc: np.ndarray, C: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocity (W, 3) m/s and NED angular rate (W, 3) rad/s by central differences.

    The rate is the NED-side one, ``R(t + dt) ≈ Exp(ω dt) R(t)``; one-sided at the window's
    ends, zero for a single view.
    """
    w = len(times)
    if w < 2:
        return np.zeros((w, 3)), np.zeros((w, 3))
    v = np.gradient(C, times, axis=0)
    lo = np.r_[0, np.arange(w - 2), w - 2]
    hi = np.r_[1, np.arange(2, w), w - 1]
    rel = Rotation.from_matrix(R_nc[hi] @ R_nc[lo].transpose(0, 2, 1)).as_rotvec()
    return v, rel / (times[hi] - times[lo])[:, None]


def _initial_points(
    tracks: Sequence[Track],
    R: np.ndarray,
    c: np.ndarray,
    K: np.ndarray,
    cap: int,
    rng: np.random.Generator,
    R_ref: np.ndarray,
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Triangulate every track at the INS poses and draw at most ``cap`` good points from each.

    Returns per track the chosen point indices, and the flattened observations (view, point,
    uv) with the stacked starting points (P, 3), in the local frame.
    """
    P_all = K[None] @ np.concatenate(
        [R.transpose(0, 2, 1), -np.einsum("wji,wj->wi", R, c)[:, :, None]], 2
    )
    chosen, starts = [], [np.zeros((0, 3))]
    views, pts, uvs = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros((0, 2))]
    base = 0
    for vi, obs in tracks:
        P = P_all[vi]
        X = triangulate_dlt(P, obs) if obs.shape[1] else np.zeros((0, 3))
        h = np.einsum("vij,nj->vni", P[:, :, :3], X) + P[:, None, :, 3]
        ok = np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(obs), axis=(0, 2))
        ok &= np.all(h[..., 2] > 0, axis=0) & ((X @ R_ref)[:, 2] > 0) & (len(vi) >= 2)
        idx = np.flatnonzero(ok)
        if len(idx) > cap:
            idx = np.sort(rng.choice(idx, cap, replace=False))
        X = refine_points(P, obs[:, idx], X[idx], iterations=3)
        idx, X = idx[np.all(np.isfinite(X), axis=1)], X[np.all(np.isfinite(X), axis=1)]
        chosen.append(idx)
        starts.append(X)
        n, v = len(idx), len(vi)
        views.append(np.repeat(vi, n))
        pts.append(base + np.tile(np.arange(n), v))
        uvs.append(obs[:, idx].reshape(-1, 2))
        base += n
    cat = np.concatenate
    return (
        chosen,
        cat(views).astype(np.int64),
        cat(pts).astype(np.int64),
        cat(uvs),
        cat(starts),
    )


def _check_tracks(tracks: Sequence[Track], w: int) -> list[Track]:
    out = []
    for i, (vi, obs) in enumerate(tracks):
        vi = check_shape(np.asarray(vi, np.int64), ["V"], f"tracks[{i}].view_index")
        obs = check_shape(np.asarray(obs, np.float64), [len(vi), "N", 2], f"tracks[{i}].obs")
        if len(vi) and (vi.min() < 0 or vi.max() >= w or len(np.unique(vi)) != len(vi)):
            raise ConfigError(
                f"tracks[{i}].view_index must be distinct views in [0, {w}), got {vi}"
            )
        out.append((vi, obs))
    return out


def adjust_window(
    R_nc: np.ndarray,
    C: np.ndarray,
    times: np.ndarray,
    tracks: Sequence[Track],
    K: np.ndarray,
    *,
    position_sigma_m: float,
    attitude_sigma_deg: float,
    loss: Literal["huber", "soft_l1", "linear"] = "huber",
    loss_px: float = 1.0,
    pixel_sigma_px: float = 0.5,
    wind_ned: np.ndarray | None = None,
    t_now: float | None = None,
    estimate_time_offset: bool = False,
    time_offset_sigma_s: float = 0.1,
    velocities_ned: np.ndarray | None = None,
    angular_rates_ned: np.ndarray | None = None,
    max_points_per_track: int = 40,
    max_iterations: int = 20,
    rng: np.random.Generator | None = None,
) -> AdjustmentResult:
    """Refine the window's poses and the tracks' points together, the INS poses as priors.

    Args:
        R_nc: (W, 3, 3) INS camera -> NED rotations of the window's sample frames.
        C: (W, 3) INS camera centres, NED metres.
        times: (W,) image times, seconds.
        tracks: per track ``(view_index (V,), obs (V, N, 2))``: the window views (distinct ints
            in [0, W)) of its V views and the undistorted pixels of its N features in them.
        K: (3, 3) intrinsics of the undistorted pinhole.
        position_sigma_m: the INS position accuracy (1 sigma per axis).
        attitude_sigma_deg: the INS attitude accuracy (1 sigma per axis).
        loss: the pixel loss; ``linear`` is plain least squares.
        loss_px: where the robust loss turns from quadratic to linear, pixels.
        pixel_sigma_px: the features' pixel noise (1 sigma), which weighs them against the
            priors (sub-pixel trackers: 0.1–0.5 px).
        wind_ned: (3,) m/s; the points are then held still in the air mass (camera centres
            ``C_k + w (t_now − t_k)``) and returned where they are at ``t_now``.
        t_now: the time the points are returned at; the latest view's by default.
        estimate_time_offset: add the shared image-to-metadata offset δ (s) as a parameter.
        time_offset_sigma_s: its prior sigma (around 0).
        velocities_ned: (W, 3) m/s; by default the INS centres' finite differences.
        angular_rates_ned: (W, 3) rad/s, NED side; by default the INS rotations' differences.
        max_points_per_track: points drawn (seeded by ``rng``) from each track.
        max_iterations: residual evaluations allowed to the solver.
        rng: the draw; ``default_rng(0)`` when None.

    Returns:
        The refined poses and points; see ``AdjustmentResult``.

    Raises:
        ShapeError: an array has the wrong shape.
        ConfigError: a sigma, the loss or a view index is invalid.
    """
    t0 = time.perf_counter()
    R_nc = check_shape(np.asarray(R_nc, np.float64), ["W", 3, 3], "R_nc")
    w = len(R_nc)
    C = check_shape(np.asarray(C, np.float64), [w, 3], "C")
    times = check_shape(np.asarray(times, np.float64), [w], "times")
    K = check_shape(np.asarray(K, np.float64), [3, 3], "K")
    sig_p = check_range(position_sigma_m, "position_sigma_m", low=0, low_open=True)
    sig_a = np.radians(check_range(attitude_sigma_deg, "attitude_sigma_deg", low=0, low_open=True))
    sig_t = check_range(time_offset_sigma_s, "time_offset_sigma_s", low=0, low_open=True)
    check_range(loss_px, "loss_px", low=0, low_open=True)
    sig_px = check_range(pixel_sigma_px, "pixel_sigma_px", low=0, low_open=True)
    if loss not in LOSSES:
        raise ConfigError(f"loss must be one of {LOSSES}, got {loss!r}")
    tracks = _check_tracks(tracks, w)
    v, om = ins_rates(R_nc, C, times)
    if velocities_ned is not None:
        v = check_shape(np.asarray(velocities_ned, np.float64), [w, 3], "velocities_ned")
    if angular_rates_ned is not None:
        om = check_shape(np.asarray(angular_rates_ned, np.float64), [w, 3], "angular_rates_ned")
    air = np.zeros((w, 3))
    if wind_ned is not None:
        wind = check_shape(np.asarray(wind_ned, np.float64), [3], "wind")
        air = wind[None] * ((times.max() if t_now is None else float(t_now)) - times)[:, None]
    origin = (C + air).mean(axis=0) if w else np.zeros(3)
    c_loc = C + air - origin
    rng = np.random.default_rng(0) if rng is None else rng
    R_ref = R_nc[-1] if w else np.eye(3)
    chosen, view, point, uv, X0 = _initial_points(
        tracks, R_nc, c_loc, K, max_points_per_track, rng, R_ref
    )

    prior_w = np.tile(np.r_[np.full(3, 1.0 / sig_a), np.full(3, 1.0 / sig_p)], w)
    if estimate_time_offset:
        prior_w = np.r_[prior_w, 1.0 / sig_t]
    m = X0 @ R_ref
    q0 = np.concatenate([m[:, :2] / m[:, 2:3], 1.0 / m[:, 2:3]], axis=1)
    # Whiten the pixels by scaling K's first two rows and the observations by 1 / sigma.
    Kw = np.diag([1.0 / sig_px, 1.0 / sig_px, 1.0]) @ K
    obs = (view, point, uv / sig_px)
    prob = _Problem(R_nc, c_loc, Kw, (v, om), obs, q0, R_ref, prior_w, estimate_time_offset)
    z = np.zeros(len(prob.x0))
    loss_fn = _robust_loss(2 * len(view), loss, float(loss_px) / sig_px)
    cost0 = 0.5 * float(np.sum(loss_fn(prob.residuals(z) ** 2)[0]))
    cost, nfev = cost0, 0
    if len(view):
        sol = least_squares(
            prob.residuals,
            z,
            jac=prob.jacobian,
            method="trf",
            tr_solver="lsmr",
            # In the whitened variables a unit step moves the residuals by about one: start
            # the trust region at the residual norm instead of 1 (saves ~5 iterations).
            x_scale=max(1.0, np.sqrt(2.0 * cost0)),
            loss=loss_fn,
            ftol=FTOL,
            f_scale=1.0,
            max_nfev=max_iterations,
            tr_options=TR_OPTIONS,
        )
        z, cost, nfev = sol.x, float(sol.cost), int(sol.nfev)
    x = prob.x_of(z)
    R, _, _, delta, X = prob.unpack(x)
    C_out = C + x[: 6 * w].reshape(w, 6)[:, 3:] - v * delta  # exactly C where nothing moved
    points, base = [], 0
    for (_, obs), idx in zip(tracks, chosen, strict=True):
        out = np.full((obs.shape[1], 3), np.nan)
        out[idx] = X[base : base + len(idx)] + origin
        base += len(idx)
        points.append(out)
    return AdjustmentResult(
        R_nc=R,
        C=C_out,
        time_offset_s=float(delta),
        points=points,
        cost_initial=cost0,
        cost_final=cost,
        n_points=len(X0),
        n_observations=len(view),
        iterations=nfev,
        ms=(time.perf_counter() - t0) * 1e3,
    )
