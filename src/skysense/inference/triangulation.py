"""N-view linear triangulation with optional Gauss–Newton refinement (paper section 2.3.5).

Written in numpy because OpenCV's ``cv2.triangulatePoints`` handles only two views and its
N-view ``cv2.sfm`` module is contrib-only (DESIGN.md "Dependency facts"); the tests hold the
two-view case to ``cv2.triangulatePoints`` and to ``kornia.geometry.epipolar``. The linear
method is the homogeneous DLT of Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., 12.2,
solved for all points at once with a batched SVD.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skysense.core.checks import check_shape
from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose


def triangulate_dlt(P: np.ndarray, x: np.ndarray, normalize_rows: bool = False) -> np.ndarray:
    """Triangulate points seen in V views by the homogeneous linear method.

    Args:
        P: (V, 3, 4) projection matrices of the undistorted pinhole.
        x: (V, N, 2) undistorted pixel positions of N points in the V views.
        normalize_rows: scale every equation to unit length. Off by default: the raw
            equations weigh each view by the point's depth in it, which for clouds seen from
            nearly one place is the better weighting (and exactly ``cv2.triangulatePoints``'s).

    Returns:
        (N, 3) points in the frame of ``P``; NaN where the solution lies at infinity.
    """
    P = check_shape(np.asarray(P, np.float64), ["V", 3, 4], "P")
    x = check_shape(np.asarray(x, np.float64), [P.shape[0], "N", 2], "x")
    _v, n = x.shape[:2]
    if n == 0:
        return np.zeros((0, 3))
    # Each view adds two rows u·P3 − P1 and v·P3 − P2 (H&Z eq. 12.2).
    rows_u = x[:, :, 0, None] * P[:, None, 2, :] - P[:, None, 0, :]  # (V, N, 4)
    rows_v = x[:, :, 1, None] * P[:, None, 2, :] - P[:, None, 1, :]
    a = np.concatenate([rows_u, rows_v], axis=0).transpose(1, 0, 2)  # (N, 2V, 4)
    if normalize_rows:
        a = a / np.maximum(np.linalg.norm(a, axis=2, keepdims=True), 1e-300)
    # The null vector of A is the eigenvector of AᵀA with the smallest eigenvalue: a 4×4
    # symmetric eigenproblem per point instead of an SVD of the 2V×4 matrix (about 4× faster,
    # and kornia's default too; agrees with the SVD to well under a millimetre at 10 km).
    _, vecs = np.linalg.eigh(np.matmul(a.transpose(0, 2, 1), a))
    xh = vecs[:, :, 0]
    w = xh[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = xh[:, :3] / w[:, None]
    out[np.abs(w) < 1e-12] = np.nan
    return out


def _homogeneous(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``P · [X; 1]`` for every view and point, (V, N, 3), as batched matrix products."""
    return np.matmul(X[None], P[:, :, :3].transpose(0, 2, 1)) + P[:, None, :, 3]


def project_points(P: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project (N, 3) points through (V, 3, 4) matrices: pixels (V, N, 2) and depths (V, N)."""
    xh = _homogeneous(P, X)
    depth = xh[..., 2]
    safe = np.where(np.abs(depth) > 1e-12, depth, 1e-12)
    return xh[..., :2] / safe[..., None], depth


def reprojection_errors(P: np.ndarray, x: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixel distance (V, N) between each observation and its point's projection."""
    uv, _ = project_points(P, X)
    return np.linalg.norm(uv - x, axis=2)


def refine_points(P: np.ndarray, x: np.ndarray, X: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Minimise each point's summed squared reprojection error by damped Gauss–Newton.

    The linear solution minimises an algebraic error; this step minimises the geometric one
    (H&Z 12.5), point by point, keeping a step only where it lowers the error.

    Args:
        P: (V, 3, 4) projection matrices.
        x: (V, N, 2) observations.
        X: (N, 3) starting points (the DLT result).
        iterations: Gauss–Newton steps.

    Returns:
        (N, 3) refined points (unchanged where a point is not finite).
    """
    X = np.array(X, np.float64)
    ok = np.all(np.isfinite(X), axis=1)
    if not ok.any():
        return X
    Pm, xm, Xm = P, x[:, ok], X[ok]
    lam = np.full(len(Xm), 1e-3)

    def cost(pts: np.ndarray) -> np.ndarray:
        return np.sum(reprojection_errors(Pm, xm, pts) ** 2, axis=0)

    c = cost(Xm)
    for _ in range(iterations):
        xh = _homogeneous(Pm, Xm)  # (V, N, 3)
        z = np.where(np.abs(xh[..., 2]) > 1e-12, xh[..., 2], 1e-12)
        r = xh[..., :2] / z[..., None] - xm  # (V, N, 2)
        # d(u)/dX = (P0 z − xh0 P2) / z², likewise for v.
        j_u = (Pm[:, None, 0, :3] * z[..., None] - xh[..., 0, None] * Pm[:, None, 2, :3]) / (z**2)[
            ..., None
        ]
        j_v = (Pm[:, None, 1, :3] * z[..., None] - xh[..., 1, None] * Pm[:, None, 2, :3]) / (z**2)[
            ..., None
        ]
        jac = np.concatenate([j_u, j_v], axis=0).transpose(1, 0, 2)  # (N, 2V, 3)
        res = np.concatenate([r[..., 0], r[..., 1]], axis=0).T  # (N, 2V)
        jac_t = jac.transpose(0, 2, 1)
        jtj = np.matmul(jac_t, jac)
        jtr = np.matmul(jac_t, res[..., None])[..., 0]
        diag = np.diagonal(jtj, axis1=1, axis2=2)
        damped = jtj + (lam[:, None] * (diag + 1e-12))[:, :, None] * np.eye(3)
        try:
            step = np.linalg.solve(damped, -jtr[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break
        cand = Xm + step
        c_new = cost(cand)
        better = np.isfinite(c_new) & (c_new < c)
        Xm = np.where(better[:, None], cand, Xm)
        c = np.where(better, c_new, c)
        lam = np.where(better, lam * 0.3, lam * 10.0)
    X[ok] = Xm
    return X


def triangulation_angles(centres: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The widest angle (N,) in degrees between the rays from any two camera centres to a point.

    Near the focus of expansion the rays stay almost parallel whatever the baseline, which is
    why such points triangulate badly (paper section 4.2).
    """
    d = X[:, None, :] - np.asarray(centres)[None, :, :]  # (N, V, 3)
    d = d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-12)
    cos = np.einsum("nai,nbi->nab", d, d)
    return np.degrees(np.arccos(np.clip(cos.min(axis=(1, 2)), -1.0, 1.0)))


def cross_speeds(centres: np.ndarray, times: np.ndarray, X: np.ndarray) -> np.ndarray:
    """How fast (N,) in m/s the views' baseline grew across each point's ray from the last view.

    A cloud surface feature that slides at ``u`` m/s over the track's time span moves its
    bearing as a range error of about ``u / cross_speed`` of the range would: the parallax
    grows with the baseline across the ray, the slide with the time (issue 12, cloud
    evolution). The same slide costs a 70 kt aircraft 3.5 times the range error of a 250 kt
    one, and points near the focus of expansion the most.

    Args:
        centres: (V, 3) camera centres of the views (in the air mass's frame when a wind is
            removed), oldest first; times: (V,) their times, s; X: (N, 3) the points.

    Returns:
        (N,) ``|(C_last − C_first) × r̂| / (t_last − t_first)`` with ``r̂`` the unit ray from the
        last camera to the point; +inf when the views span no time.
    """
    C = check_shape(np.asarray(centres, np.float64), ["V", 3], "centres")
    t = check_shape(np.asarray(times, np.float64), [C.shape[0]], "times")
    X = check_shape(np.asarray(X, np.float64), ["N", 3], "X")
    span = float(t[-1] - t[0])
    if span <= 0:
        return np.full(len(X), np.inf)
    r = X - C[-1]
    r = r / np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-12)
    return np.linalg.norm(np.cross(C[-1] - C[0], r), axis=1) / span


def slide_range_errors(
    P: np.ndarray, x: np.ndarray, X: np.ndarray, times: np.ndarray, angle_deg: np.ndarray,
    focal_px: float,
) -> np.ndarray:
    """The range error (N,), as a share of the range, that each point's measured slide implies.

    A feature sliding over an evolving cloud at a steady rate moves its bearing along its
    epipolar line, which the triangulation takes for parallax (a range error), and across it,
    which no point can explain: after the fit that part stays in the residuals as a ramp in
    time. Its slope ``s`` (px/s, fitted over the track's views) is the slide across the ray
    as the camera sees it; over the track's span ``T`` it is ``s T`` pixels against the
    parallax ``f α`` (``α`` the widest angle between the point's rays). Their ratio is the
    range error a slide of the same speed along the epipolar line would cost: the measured
    counterpart of the assumed ``surface_drift_ms / cross_speed`` of :func:`range_error_held`
    (a slide ``u`` m/s across the ray gives ``u / cross_speed``). Written by hand: the
    quantity is this project's own.

    Args:
        P: (V, 3, 4) projection matrices; x: (V, N, 2) undistorted observations; X: (N, 3) the
            fitted points (frame of ``P``); times: (V,) the views' times, s; angle_deg: (N,)
            from :func:`triangulation_angles`; focal_px: the pinhole's focal length, px.

    Returns:
        (N,) ``|s| T / (f α)``: 0 when the views span no time, +inf where ``α`` is 0.
    """
    P = check_shape(np.asarray(P, np.float64), ["V", 3, 4], "P")
    x = check_shape(np.asarray(x, np.float64), [P.shape[0], "N", 2], "x")
    X = check_shape(np.asarray(X, np.float64), [x.shape[1], 3], "X")
    t = check_shape(np.asarray(times, np.float64), [P.shape[0]], "times")
    ang = check_shape(np.asarray(angle_deg, np.float64), [x.shape[1]], "angle_deg")
    tc = t - t.mean()
    den = float(np.sum(tc * tc))
    if den <= 0:
        return np.zeros(x.shape[1])
    uv, _ = project_points(P, X)
    slope = np.einsum("v,vnk->nk", tc, x - uv) / den  # (N, 2) px/s
    slide_px = np.linalg.norm(slope, axis=1) * float(t[-1] - t[0])
    par = focal_px * np.radians(ang)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(par > 0, slide_px / par, np.inf)  # no parallax: no range to trust


def range_error_held(
    cross_speed: np.ndarray,
    surface_drift_ms: float,
    max_drift_range_error: float,
    wind_sigma_ms: float = 0.0,
    max_wind_range_error: float | None = None,
) -> np.ndarray:
    """Which points (N,) to hold back for the range error a velocity error would cost them.

    A velocity error ``u`` (m/s) across the ray costs about ``u / cross_speed`` of the range
    (:func:`cross_speeds`). Two such errors are gated: a surface sliding at
    ``surface_drift_ms`` (cloud evolution; off at 0), bounded by ``max_drift_range_error``, and
    the wind estimate's uncertainty across the flight path ``wind_sigma_ms``, bounded by
    ``max_wind_range_error`` (off when None). A point is held when either error exceeds its
    bound (strictly).

    Args:
        cross_speed: (N,) m/s, from :func:`cross_speeds`.
    """
    speed = np.asarray(cross_speed, np.float64)
    held = np.zeros(speed.shape, bool)
    if surface_drift_ms > 0:
        held |= surface_drift_ms > max_drift_range_error * speed
    if max_wind_range_error is not None and wind_sigma_ms > 0:
        held |= wind_sigma_ms > max_wind_range_error * speed
    return held


def air_mass_poses(
    poses: Sequence[Pose], times: Sequence[float], t_now: float, wind_ned: np.ndarray
) -> list[Pose]:
    """Camera poses in the frame of an air mass drifting with ``wind_ned`` (m/s), at ``t_now``.

    A cloud drifting with the wind sits at ``X + w (t − t_now)`` at time t; moving each camera
    centre by ``w (t_now − t)`` holds the cloud still, so triangulation returns where the cloud
    is at ``t_now``.
    """
    w = np.asarray(wind_ned, float)
    return [Pose(p.R_nc, p.C + w * (t_now - tk)) for p, tk in zip(poses, times, strict=True)]


def view_matrices(
    poses: Sequence[Pose], camera: Camera, reference: Pose | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Projection matrices for a track's views, in a frame chosen for conditioning.

    Args:
        poses: the views' camera poses (absolute, NED).
        camera: the intrinsics (distortion is removed from the observations beforehand).
        reference: ``None`` for absolute poses (the frame is NED shifted to the views' mean
            centre); otherwise the paper's setting, poses relative to this reference camera
            (the frame is the reference camera's).

    Returns:
        P (V, 3, 4), and the rotation (3, 3) and offset (3,) that map points of that frame
        back to NED: ``X_ned = X @ R.T + offset``.
    """
    R_cn = np.stack([p.R_cn for p in poses])
    C = np.stack([p.C for p in poses])
    if reference is None:
        c0 = C.mean(axis=0)
        t = -np.einsum("vij,vj->vi", R_cn, C - c0)
        rot, off = np.eye(3), c0
        R_loc = R_cn
    else:
        # x_c = R_cn,k (R_nc,0 X0 + C0 − C_k): relative rotation and translation per view.
        R_loc = R_cn @ reference.R_nc
        t = -np.einsum("vij,vj->vi", R_cn, C - reference.C)
        rot, off = reference.R_nc, reference.C
    P = camera.K[None] @ np.concatenate([R_loc, t[:, :, None]], axis=2)
    return P, rot, off
