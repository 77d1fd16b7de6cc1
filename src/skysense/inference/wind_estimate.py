"""Estimate the wind (the common drift of the clouds) from feature tracks, online (issue 12).

A cloud point drifting with the wind ``w`` (NED, m/s) is at ``X + w (t − t_now)`` at time t, so
view k of a track sees it through ``x_k ~ K R_cn,k (X − C_k − w τ_k)`` with ``τ_k = t_now − t_k``.
That is linear in the point and the wind *jointly*, so each observation gives two DLT-style
rows ``(u K3 − K1) R_cn,k (X − C_k − w τ_k) = 0`` (likewise v; Hartley & Zisserman, *Multiple
View Geometry*, 2nd ed., 12.2, with the wind as three extra unknowns shared by every point).
No library solves this structured system (cv2 and scipy triangulate static points only), so it
is solved here: each point's 3×3 block is eliminated (the Schur complement onto w, as in bundle
adjustment, H&Z A6.3), the rows are reweighted by 1/depth (residuals in pixels) and by Huber
weights (outlier features), a pseudo-observation holds the vertical wind near 0. Gauss–Newton
on the pixel errors (the same rows at the projections) then refines the linear solution.

Observability: in straight flight at constant speed the along-track wind is exactly
unobservable. Moving every point away from the current camera by a factor λ and replacing
``w`` by ``v − λ (v − w)`` (v the ground velocity) reproduces every image. Only the component
across ``v − w`` is measured, and that is the one that moves the focus of expansion and spoils
the depth near it. The along-track part only scales all depths by ``|v| / |v − w|`` (2 m/s at
128 m/s: 1.6 %). Turns and speed changes make it observable, and the
:class:`~skysense.inference.wind_filter.WindFilter` adds up what each track adds.
:func:`measure_wind` reports an unobserved direction with the variance
``UNOBSERVED_SIGMA_MS²`` and keeps the prior's value (or 0) there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skysense.core.checks import check_shape

#: standard deviation (m/s) reported for a wind direction the tracks do not determine
UNOBSERVED_SIGMA_MS = 1000.0
#: a direction whose standard deviation would exceed this (m/s) is treated as unobserved
OBSERVED_MAX_SIGMA_MS = 100.0

Track = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class WindMeasurement:
    """One wind measurement from a set of tracks.

    Attributes:
        wind_ned: (3,) wind, NED m/s.
        cov: (3, 3) its covariance, (m/s)²; a direction the tracks do not determine has the
            variance ``UNOBSERVED_SIGMA_MS²``.
        n_points: points used (those with enough views).
        n_tracks: tracks that contributed points.
        rms_px: root mean square reprojection error of the Huber inliers, px.
        n_unobserved: directions left at the prior (1 in straight flight, see module notes).
    """

    wind_ned: np.ndarray
    cov: np.ndarray
    n_points: int
    n_tracks: int
    rms_px: float
    n_unobserved: int

    @property
    def sigma_ms(self) -> np.ndarray:
        """(3,) standard deviation per NED axis, m/s."""
        return np.sqrt(np.diag(self.cov))


def _prepare(tracks: Sequence[Track], K: np.ndarray, t_now: float, min_views: int) -> dict:
    """Stack every view of every point, components first: M (3, 3, N, V), cam (3, N, V), ...

    Component-first arrays turn the per-point 3×3 algebra into elementwise numpy on (N, V)
    arrays, which is ~10× faster than batched tiny matmuls. Unseen views have ``valid`` False.
    """
    parts = []
    for i, (obs, R_cn, C, times) in enumerate(tracks):
        R_cn = check_shape(np.asarray(R_cn, np.float64), ["V", 3, 3], f"tracks[{i}].R_cn")
        v = R_cn.shape[0]
        obs = check_shape(np.asarray(obs, np.float64), [v, "N", 2], f"tracks[{i}].obs")
        C = check_shape(np.asarray(C, np.float64), [v, 3], f"tracks[{i}].C")
        tau = t_now - check_shape(np.asarray(times, np.float64), [v], f"tracks[{i}].times")
        seen = np.all(np.isfinite(obs), axis=2)  # (V, N)
        keep = seen.sum(axis=0) >= min_views
        if keep.any():
            parts.append((obs[:, keep], R_cn, C, tau, seen[:, keep]))
    if not parts:
        return {}
    v_max = max(p[1].shape[0] for p in parts)
    n = sum(p[0].shape[1] for p in parts)
    # A local frame (origin at the mean camera centre) keeps the normal equations conditioned.
    allc = np.concatenate([p[2] for p in parts])
    c0 = allc.mean(axis=0)
    M, cam = np.zeros((3, 3, n, v_max)), np.zeros((3, n, v_max))
    tau, valid, uv = np.zeros((n, v_max)), np.zeros((n, v_max), bool), np.zeros((2, n, v_max))
    vel = []
    j = 0
    for obs, R_cn, C, tk, seen in parts:
        v, k = obs.shape[:2]
        M[:, :, j : j + k, :v] = np.matmul(K[None], R_cn).transpose(1, 2, 0)[:, :, None]
        cam[:, j : j + k, :v] = (C - c0).T[:, None]
        tau[j : j + k, :v] = tk[None]
        valid[j : j + k, :v] = seen.T
        uv[:, j : j + k, :v] = np.where(seen[..., None], obs, 0.0).transpose(2, 1, 0)
        if np.ptp(tk) > 0:
            vel.append((C[np.argmin(tk)] - C[np.argmax(tk)]) / np.ptp(tk))
        j += k
    track_v = np.mean(vel, axis=0) if vel else np.zeros(3)
    return {
        "M": M,
        "cam": cam,
        "tau": tau,
        "valid": valid,
        "uv": uv,
        "n_tracks": len(parts),
        "velocity": track_v,
    }


def _two(x: np.ndarray) -> np.ndarray:
    """(..., N, V) per-view values repeated for the u and v rows: (..., N, 2V), u rows first."""
    return np.concatenate([x, x], axis=-1)


def _rows(M: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Rows ``(u K3 − K1) R_cn`` and ``(v K3 − K2) R_cn`` as (3, N, 2V).

    With the observed pixels these are the DLT rows; with the projected ones divided by the
    depth they are minus the pixel Jacobian ``∂û/∂X`` (and τ times them ``∂û/∂w``).
    """
    return np.concatenate([uv[0] * M[2] - M[0], uv[1] * M[2] - M[1]], axis=-1)


def _blocks(a: np.ndarray, rhs: np.ndarray, weight: np.ndarray, tau2: np.ndarray) -> tuple:
    """Normal equations of the weighted rows ``a · (X − τ w) = rhs``, a (3, N, R).

    Returns:
        H_XX (3, 3, N), H_Xw (3, 3, N), H_ww (3, 3), b_X (3, N), b_w (3,).
    """
    wa = weight * a
    wat = wa * tau2
    h_xx = np.einsum("inr,jnr->ijn", wa, a)
    h_xw = -np.einsum("inr,jnr->ijn", wat, a)
    h_ww = (wat * tau2).reshape(3, -1) @ a.reshape(3, -1).T
    b_x = np.einsum("inr,nr->in", wa, rhs)
    b_w = -(wat.reshape(3, -1) @ rhs.reshape(-1))
    return h_xx, h_xw, h_ww, b_x, b_w


def _inv3(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses (3, 3, N) of symmetric blocks by cofactors; zero where (nearly) singular."""
    c = np.empty_like(h)
    for i in range(3):
        for j in range(3):
            r, q = [k for k in range(3) if k != j], [k for k in range(3) if k != i]
            c[i, j] = (-1) ** (i + j) * (
                h[r[0], q[0]] * h[r[1], q[1]] - h[r[0], q[1]] * h[r[1], q[0]]
            )
    det = np.einsum("in,in->n", h[0], c[:, 0])
    scale = (h[0, 0] + h[1, 1] + h[2, 2]) / 3.0
    ok = det > 1e-13 * np.maximum(scale, 1e-300) ** 3
    return c / np.where(ok, det, 1.0) * ok, ok


def _project(s: dict, X: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Projections (2, N, V) and depths (N, V) of local points X (3, N) drifting with w."""
    rel = X[:, :, None] - s["cam"] - s["tau"] * w[:, None, None]
    p = np.einsum("ijnv,jnv->inv", s["M"], rel)
    z = np.where(np.abs(p[2]) > 1e-9, p[2], 1e-9)
    return p[:2] / z, z


def _residuals(s: dict, X: np.ndarray, w: np.ndarray, huber_px: float) -> tuple:
    """Pixel residuals (2, N, V), depths (N, V) and Huber weights (N, V) (0 where unseen)."""
    uv_hat, z = _project(s, X, w)
    res = np.where(s["valid"], s["uv"] - uv_hat, 0.0)
    err = np.sqrt(res[0] ** 2 + res[1] ** 2)
    huber = np.where(err <= huber_px, 1.0, huber_px / np.maximum(err, 1e-12)) * s["valid"]
    return res, z, huber, uv_hat


def _depth_weights(s: dict, z: np.ndarray) -> np.ndarray:
    """1/z² (N, V), z clipped to [¼, 4]× its median: a point near the focus of expansion may
    triangulate far off, even behind, while w is still wrong; its rows keep a sane weight."""
    zv = z[s["valid"] & (z > 0)]
    med = float(np.median(zv)) if zv.size else 1.0
    return 1.0 / np.clip(z, 0.25 * med, 4.0 * med) ** 2


def _robust_sigma(res: np.ndarray, valid: np.ndarray, n_params: int) -> float:
    """Residual standard deviation per pixel coordinate from the MAD (robust to outliers)."""
    r = res[:, valid].ravel()
    mad = 1.4826 * float(np.median(np.abs(r))) if r.size else 0.0
    return max(mad * np.sqrt(r.size / max(r.size - n_params, 1)), 1e-6)


def _solve_wind(info: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Solve ``info · w = rhs`` with w = 0 in directions with (almost) no information."""
    lam, vec = np.linalg.eigh(info)
    # A direction counts as unobserved when its standard deviation would exceed 100 m/s, or
    # when its information is at the rounding level of the largest (the exact null direction of
    # straight flight comes out at 1e-15..1e-8 of it through the ill-conditioned point blocks).
    seen = lam > max(1.0 / OBSERVED_MAX_SIGMA_MS**2, 1e-6 * float(lam[-1]))
    coef = np.where(seen, (vec.T @ rhs) / np.where(seen, lam, 1.0), 0.0)
    var = np.where(seen, 1.0 / np.where(seen, lam, 1.0), UNOBSERVED_SIGMA_MS**2)
    return vec @ coef, (vec * var) @ vec.T, int((~seen).sum())


def _step_points(X: np.ndarray, dX: np.ndarray, c_ref: np.ndarray) -> np.ndarray:
    """Apply a Gauss–Newton step to points (3, N) in inverse coordinates about c_ref (3, N).

    ``q = d / |d|²`` (d = X − c_ref) is to first order the same step, but moves a far point
    in inverse depth, in which its projections are nearly linear: near the focus of
    expansion a metre-space step would overshoot the depth by kilometres.
    """
    d = X - c_ref
    r2 = np.sum(d * d, axis=0)
    q = d / r2
    dq = (dX - 2.0 * d * np.sum(d * dX, axis=0) / r2) / r2
    # Damp a step that would shrink the inverse depth below a quarter (depth ×4) or flip it.
    qq = np.sum(q * q, axis=0)
    shrink = -np.sum(dq * q, axis=0)
    alpha = np.where(shrink > 0.75 * qq, 0.75 * qq / np.where(shrink > 0, shrink, 1.0), 1.0)
    qn = q + alpha * dq
    return c_ref + qn / np.sum(qn * qn, axis=0)


def _schur(blocks: tuple, min_points: int) -> tuple | None:
    """Eliminate every point's block: the reduced (3, 3) matrix and (3,) vector onto w."""
    h_xx, h_xw, h_ww, b_x, b_w = blocks
    inv, ok = _inv3(h_xx)
    if ok.sum() < min_points:
        return None
    h_wx_inv = np.einsum("jin,jkn->ikn", h_xw, inv)
    schur = h_ww - np.einsum("ijn,jkn->ik", h_wx_inv, h_xw)
    g = b_w - np.einsum("ijn,jn->i", h_wx_inv, b_x)
    return schur, g, inv, ok


def measure_wind(
    tracks: Sequence[Track],
    K: np.ndarray,
    t_now: float,
    *,
    huber_px: float = 1.0,
    iterations: int = 3,
    vertical_sigma_ms: float = 0.05,
    prior: tuple[np.ndarray, np.ndarray | None] | None = None,
    min_points: int = 20,
    min_views: int = 3,
    along_track_sigma_ms: float | None = None,
) -> WindMeasurement | None:
    """Measure the wind from feature tracks, solving all points and the wind jointly.

    Args:
        tracks: per track ``(obs, R_cn, C, times)``: obs (V, N, 2) undistorted pixels (NaN where
            a feature is not seen), R_cn (V, 3, 3) NED -> camera, C (V, 3) camera centres (NED,
            m), times (V,) in s. V may differ between tracks.
        K: (3, 3) intrinsics of the undistorted pinhole.
        t_now: the time the points are solved for (the latest sample frame), s.
        huber_px: Huber threshold on each observation's reprojection error, px.
        iterations: Gauss–Newton steps after the linear solve (>= 1).
        vertical_sigma_ms: standard deviation of the pseudo-observation ``w_down = 0``, m/s.
        prior: optional ``(wind (3,), cov (3, 3))``: the start and the value the along-track
            hold keeps, and information added to the solve (the result includes it: do not
            feed it to a filter holding the same prior). ``cov`` None adds no information:
            the wind is then only the start and the held value.
        min_points: fewest points seen in ``min_views`` views for a measurement.
        min_views: fewest views for a point to count.
        along_track_sigma_ms: a pseudo-observation holding the wind along the tracks' mean
            ground velocity at the prior (or 0) with this standard deviation; None frees it.

    Returns:
        The measurement, or None when too few points/views or the system is singular.
    """
    K = check_shape(np.asarray(K, np.float64), [3, 3], "K")
    s = _prepare(tracks, K, float(t_now), min_views)
    if not s or s["uv"].shape[1] < min_points:
        return None
    w_ref, prior_info = np.zeros(3), np.zeros((3, 3))
    if prior is not None:
        w_ref = check_shape(np.array(prior[0], np.float64), [3], "prior wind")
        if prior[1] is not None:
            prior_cov = check_shape(np.asarray(prior[1], np.float64), [3, 3], "cov")
            prior_info = np.linalg.inv(prior_cov)
    fixed = np.diag([0.0, 0.0, 1.0 / vertical_sigma_ms**2]) + prior_info
    if along_track_sigma_ms is not None:
        v_dir = s["velocity"] / max(float(np.linalg.norm(s["velocity"])), 1e-9)
        along = np.outer(v_dir, v_dir) / along_track_sigma_ms**2
        fixed, prior_info = fixed + along, prior_info + along
    fixed_rhs = prior_info @ w_ref
    n_params = 3 * s["uv"].shape[1] + 3
    valid, tau2 = s["valid"], _two(s["tau"])
    a_obs = _rows(s["M"], s["uv"])
    rhs_obs = np.einsum("inr,inr->nr", a_obs, _two(s["cam"]))  # a · (C − c0)
    # 1. The static DLT with the wind at its prior (today's air-mass triangulation).
    w = w_ref.copy()
    one = _two(valid.astype(float))
    h_xx, _, _, b_x, _ = _blocks(
        a_obs, rhs_obs + np.einsum("inr,i->nr", a_obs, w) * tau2, one, tau2
    )
    X = np.einsum("ijn,jn->in", _inv3(h_xx)[0], b_x)
    res, z, huber, _ = _residuals(s, X, w, huber_px)
    # 2. The joint linear solve for (X, w): rows weighted by Huber / depth². Its algebraic error
    # falls as the scene shrinks onto the current camera (w -> ground velocity), so the
    # along-track wind is held at the prior here; step 3 frees it where the flight path lets.
    v = s["velocity"]
    v_hat = v / max(float(np.linalg.norm(v)), 1e-9)
    gauge = np.outer(v_hat, v_hat) / 0.01**2
    sigma = _robust_sigma(res, valid, n_params)
    blocks = _blocks(a_obs, rhs_obs, _two(huber * _depth_weights(s, z)), tau2)
    red = _schur(blocks, min_points)
    if red is None:
        return None
    schur, g, inv, ok = red
    w = _solve_wind(schur / sigma**2 + fixed + gauge, g / sigma**2 + fixed_rhs + gauge @ w_ref)[0]
    X = np.einsum("ijn,jn->in", inv, blocks[3] - np.einsum("ijn,j->in", blocks[1], w))
    c_ref = s["cam"][
        :, np.arange(len(s["tau"])), np.argmin(np.where(valid, s["tau"], np.inf), axis=1)
    ]
    # 3. Gauss–Newton on the pixel errors (the same rows at the projections, over the depth),
    # Huber-weighted (IRLS); points behind a camera sit out. Steps are not line-searched (a
    # point the linear solve put far too close can make the robust cost rise for a step).
    res, z, huber, uv_hat = _residuals(s, X, w, huber_px)
    sigma = _robust_sigma(res, valid, n_params)
    cov = None
    for _ in range(iterations):
        front = np.all((z > 0) | ~valid, axis=1)[:, None]
        a = _rows(s["M"], uv_hat) / _two(z)
        rhs = -np.concatenate([res[0], res[1]], axis=-1)
        blocks = _blocks(a, rhs, _two(huber * front), tau2)
        red = _schur(blocks, min_points)
        if red is None:
            return None
        schur, g, inv, ok = red
        info = schur / sigma**2 + fixed
        dw, cov, n_unobserved = _solve_wind(info, g / sigma**2 + fixed_rhs - fixed @ w)
        dX = np.einsum("ijn,jn->in", inv, blocks[3] - np.einsum("ijn,j->in", blocks[1], dw))
        X, w = _step_points(X, dX, c_ref), w + dw
        res, z, huber, uv_hat = _residuals(s, X, w, huber_px)
        sigma = _robust_sigma(res, valid, n_params)
    if cov is None:
        return None
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(w))):
        return None
    res = _residuals(s, X, w, huber_px)[0]
    err = np.sqrt(res[0] ** 2 + res[1] ** 2)[valid]
    inl = err[err <= huber_px]
    rms = float(np.sqrt(np.mean(inl**2))) if inl.size else float("nan")
    if along_track_sigma_ms is not None:
        # the hold is a prior, not a measurement: the direction is reported unobserved, so a
        # filter keeps its own value and uncertainty there
        cov = cov + np.outer(v_dir, v_dir) * UNOBSERVED_SIGMA_MS**2
        n_unobserved = max(n_unobserved, 1)
    return WindMeasurement(w, cov, int(ok.sum()), int(s["n_tracks"]), rms, n_unobserved)
