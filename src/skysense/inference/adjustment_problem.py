"""The window adjustment's least-squares problem: residuals and their analytic sparse Jacobian.

:class:`_Problem` holds one window's constants, the parameter layout (per view a rotation vector
and a centre offset, the shared time offset, per point a bearing and inverse depth), the
pixel and prior residuals and their Jacobian (10 non-zeros per pixel row, built for all
observations at once), and the block whitening the solver works in. :func:`_robust_loss` is
the pixel-only robust loss handed to ``scipy.optimize.least_squares``; ``skew`` and
``left_jacobian`` are the SO(3) helpers of the rotation derivatives.
:func:`skysense.inference.adjustment.adjust_window` builds and solves it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation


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
