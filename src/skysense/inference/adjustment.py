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
on the mean camera centre (see ``_Problem``). Residuals: pixels over their sigma, then the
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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from skysense.core.checks import check_range, check_shape
from skysense.core.errors import ConfigError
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


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (..., 3, 3) of vectors (..., 3): ``skew(a) @ b == a × b``."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([z, -w, y, w, z, -x, -y, x, z], axis=-1).reshape(*v.shape[:-1], 3, 3)


def left_jacobian(phi: np.ndarray) -> np.ndarray:
    """SO(3) left Jacobians (W, 3, 3): ``Exp(φ + dφ) ≈ Exp(J_l(φ) dφ) Exp(φ)``.

    ``J_l = I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²`` (Barfoot, *State Estimation for
    Robotics*, eq. 7.77b), with the Taylor series below 1e-4 rad.
    """
    th = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = th < 1e-4
    ths = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(ths)) / ths**2)
    b = np.where(small, 1.0 / 6.0 - th**2 / 120.0, (ths - np.sin(ths)) / ths**3)
    s = skew(phi)
    return np.eye(3) + a * s + b * (s @ s)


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


def _robust_loss(n_pixel_rows: int, kind: str, s: float) -> Callable[[np.ndarray], np.ndarray]:
    """A scipy loss callable: ``kind`` on the first ``n_pixel_rows`` residuals, squares after.

    It returns ρ'' = 0, i.e. iteratively reweighted Gauss–Newton (as GTSAM's robust noise
    models): with scipy's own Huber (whose ρ'' cancels ρ' in the linear part, so outlier rows
    drop out of the model entirely) the solver needed 35 instead of 5 iterations here.
    """

    def loss(z: np.ndarray) -> np.ndarray:
        out = np.empty((3, z.size))
        out[0], out[1], out[2] = z, 1.0, 0.0
        zp = z[:n_pixel_rows]
        if kind == "huber":
            big = zp > s * s
            r = np.sqrt(zp[big])
            out[0, :n_pixel_rows][big] = 2.0 * s * r - s * s
            out[1, :n_pixel_rows][big] = s / r
        elif kind == "soft_l1":
            t = 1.0 + zp / (s * s)
            out[0, :n_pixel_rows] = 2.0 * s * s * (np.sqrt(t) - 1.0)
            out[1, :n_pixel_rows] = t**-0.5
        return out

    return loss


def _whitener(H: np.ndarray) -> np.ndarray:
    """``L⁻ᵀ`` for blocks ``H = L Lᵀ`` (..., n, n), so that ``Tᵀ H T = I``."""
    n = H.shape[-1]
    ridge = 1e-12 * np.trace(H, axis1=-2, axis2=-1)[..., None, None] + 1e-300
    L = np.linalg.cholesky(H + ridge * np.eye(n))
    return np.linalg.inv(L).swapaxes(-1, -2)


class _Problem:
    """One window: constants, index arrays and the change of variables the solver works in.

    Raw parameters x: per view ``[φ (3), Δc (3)]``, then δ (if estimated), then per point its
    ``(α, β, ρ)``: the point is ``R_ref [α, β, 1] / ρ`` in the local frame (inverse depth,
    Civera et al. 2008: a cloud's depth is its one weak direction, and this keeps it apart from
    the well-seen bearing). The solver sees ``x = x0 + T z`` with T block-diagonal (6×6 per
    view, 1×1 for δ, 3×3 per point) whitening the Gauss–Newton blocks at x0: block-Jacobi
    preconditioning for LSMR, which then needs about 35 instead of about 170 iterations.
    """

    def __init__(
        self,
        R0: np.ndarray,
        c0: np.ndarray,
        K: np.ndarray,
        rates: tuple[np.ndarray, np.ndarray],
        obs: tuple[np.ndarray, np.ndarray, np.ndarray],
        q0: np.ndarray,
        R_ref: np.ndarray,
        prior_w: np.ndarray,
        with_delta: bool,
    ) -> None:
        self.R0, self.c0, self.K, (self.v, self.omega) = R0, c0, K, rates
        self.view, self.point, self.uv = obs
        self.R_ref, self.prior_w, self.with_delta = R_ref, prior_w, with_delta
        w, m, n = len(R0), len(self.view), len(q0)
        self.w, self.n_pose = w, 6 * w + int(with_delta)
        self.x0 = np.concatenate([np.zeros(self.n_pose), q0.ravel()])
        cols = [6 * self.view[:, None] + np.arange(6)]
        if with_delta:
            cols.append(np.full((m, 1), 6 * w))
        cols.append(self.n_pose + 3 * self.point[:, None] + np.arange(3))
        row = np.concatenate(cols, axis=1)  # (M, q)
        q = row.shape[1]
        prior_cols = np.repeat(6 * np.arange(w)[:, None] + np.arange(6), 6, axis=0).ravel()
        self._cols = np.concatenate(
            [np.repeat(row[:, None, :], 2, axis=1).ravel(), prior_cols, [6 * w] * with_delta]
        )
        ends = [np.arange(1, 2 * m + 1) * q, 2 * m * q + 6 * np.arange(1, 6 * w + 1)]
        ends.append(2 * m * q + 36 * w + np.arange(1, 1 + with_delta))
        self._indptr = np.concatenate([[0], *ends])
        self._shape = (2 * m + self.n_pose, self.n_pose + 3 * n)
        # Whiten with the Gauss–Newton blocks at x0 (pixel rows and priors).
        jp, jd, jx = self._raw_blocks(self.x0)
        by_view = sp.csr_matrix((np.ones(m), (self.view, np.arange(m))), shape=(w, m))
        by_point = sp.csr_matrix((np.ones(m), (self.point, np.arange(m))), shape=(n, m))
        hp = (by_view @ np.einsum("mri,mrj->mij", jp, jp).reshape(m, 36)).reshape(w, 6, 6)
        hp = hp + np.eye(6) * prior_w[: 6 * w].reshape(w, 1, 6) ** 2
        hx = (by_point @ np.einsum("mri,mrj->mij", jx, jx).reshape(m, 9)).reshape(n, 3, 3)
        self.Tp, self.Tx = _whitener(hp), _whitener(hx)
        self.td = 1.0 / np.sqrt(np.sum(jd**2) + prior_w[-1] ** 2) if with_delta else 0.0

    def x_of(self, z: np.ndarray) -> np.ndarray:
        """Raw parameters from the solver's whitened ones."""
        pose = np.einsum("wij,wj->wi", self.Tp, z[: 6 * self.w].reshape(self.w, 6)).ravel()
        pts = np.einsum("nij,nj->ni", self.Tx, z[self.n_pose :].reshape(-1, 3)).ravel()
        return self.x0 + np.concatenate([pose, z[6 * self.w : self.n_pose] * self.td, pts])

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """Rotations, Exp(φ), local centres, δ and local points (P, 3) from raw parameters."""
        pose = x[: 6 * self.w].reshape(self.w, 6)
        delta = x[6 * self.w] if self.with_delta else 0.0
        r_phi = Rotation.from_rotvec(pose[:, :3]).as_matrix()
        R = r_phi @ Rotation.from_rotvec(-self.omega * delta).as_matrix() @ self.R0
        c = self.c0 - self.v * delta + pose[:, 3:]
        q = x[self.n_pose :].reshape(-1, 3)
        X = np.concatenate([q[:, :2], np.ones((len(q), 1))], axis=1) / q[:, 2:3] @ self.R_ref.T
        return R, r_phi, c, delta, X

    def residuals(self, z: np.ndarray) -> np.ndarray:
        """Pixel residuals (2M,) interleaved u, v, then the whitened priors."""
        x = self.x_of(z)
        R, _, c, _, X = self.unpack(x)
        M = (self.K @ R.transpose(0, 2, 1))[self.view]
        h = (M @ (X[self.point] - c[self.view])[:, :, None])[:, :, 0]
        r = h[:, :2] / h[:, 2:3] - self.uv
        return np.concatenate([r.ravel(), x[: self.n_pose] * self.prior_w])

    def _raw_blocks(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d(pixels)/d(raw x): per observation (M, 2, 6) pose, (M, 2, 1) δ, (M, 2, 3) point."""
        R, r_phi, c, _, X = self.unpack(x)
        d = X[self.point] - c[self.view]  # (M, 3)
        M = (self.K @ R.transpose(0, 2, 1))[self.view]  # (M, 3, 3)
        h = (M @ d[:, :, None])[:, :, 0]
        iz = 1.0 / h[:, 2]
        # d r / d X, x_c = Rᵀ (X − c): d(h_i / h_2) = (dh_i − (h_i / h_2) dh_2) / h_2.
        B = (M[:, :2, :] - (h[:, :2] * iz[:, None])[:, :, None] * M[:, None, 2, :]) * iz[
            :, None, None
        ]
        # d r / dε for R -> Exp(ε) R: d x_c = Rᵀ [d]× ε, and bᵀ [d]× = (b × d)ᵀ.
        i, j = [1, 2, 0], [2, 0, 1]
        j_eps = B[:, :, i] * d[:, None, j] - B[:, :, j] * d[:, None, i]
        pose = x[: 6 * self.w].reshape(self.w, 6)
        jp = np.concatenate([j_eps @ left_jacobian(pose[:, :3])[self.view], -B], axis=2)
        # δ turns R by Exp(−R_φ ω dδ) on the NED side and moves c by −v dδ.
        de = -(r_phi @ self.omega[:, :, None])[self.view]
        jd = j_eps @ de + B @ self.v[self.view][:, :, None]
        q = x[self.n_pose :].reshape(-1, 3)
        ir = 1.0 / q[:, 2]
        G = np.zeros((len(q), 3, 3))  # d X / d(α, β, ρ) before R_ref
        G[:, 0, 0] = G[:, 1, 1] = ir
        G[:, :2, 2] = -q[:, :2] * (ir * ir)[:, None]
        G[:, 2, 2] = -ir * ir
        return jp, jd, B @ (self.R_ref @ G)[self.point]

    def jacobian(self, z: np.ndarray) -> sp.csr_matrix:
        """The analytic sparse Jacobian of ``residuals`` with respect to z."""
        jp, jd, jx = self._raw_blocks(self.x_of(z))
        blocks = [jp @ self.Tp[self.view]]
        if self.with_delta:
            blocks.append(jd * self.td)
        blocks.append(jx @ self.Tx[self.point])
        prior = self.prior_w[: 6 * self.w].reshape(self.w, 6, 1) * self.Tp
        data = [np.concatenate(blocks, axis=2).ravel(), prior.ravel()]
        data.append(self.prior_w[6 * self.w :] * self.td)
        return sp.csr_matrix((np.concatenate(data), self._cols, self._indptr), shape=self._shape)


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
