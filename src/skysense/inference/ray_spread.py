"""An inverse sensor model for points whose range the geometry cannot pin down (issue 24).

A cloud surface that slides at ``u`` m/s under a feature moves its bearing as a range error
of about ``u / cross_speed`` of the range would (``triangulation.cross_speeds``). The paper's
grid rule puts every point's whole evidence into the one cell it falls in, so points whose
geometry cannot tell a slide from parallax (near the focus of expansion, at low speed) occupy
confident wrong cells. Here each point's evidence is spread along its ray as a Gaussian in
range with that relative sigma: a point with a sharp range still lands in its one cell, a
point with a vague one adds a little to each cell along the stretch of ray it may lie on, and
only the cells that many points agree on reach the occupied threshold.

No maintained library does this for sparse triangulated points (OctoMap's ``insertPointCloud``
takes exact end points and marks the rays free); written here, a few lines of NumPy.
"""

from __future__ import annotations

import math

import numpy as np

from skysense.core.checks import check_shape


def range_sigma(cross_speed: np.ndarray, slide_ms: float, max_sigma: float) -> np.ndarray:
    """Each point's relative range sigma (N,): ``slide_ms / cross_speed``, at most
    ``max_sigma``; 0 where ``slide_ms`` is 0 (off) or the cross speed is infinite."""
    speed = np.asarray(cross_speed, np.float64)
    if slide_ms <= 0:
        return np.zeros(speed.shape)
    return np.minimum(slide_ms / np.maximum(speed, 1e-9), max_sigma)


def spread_along_rays(
    points: np.ndarray,
    centres: np.ndarray,
    sigma: np.ndarray,
    step_m: float,
    reach: float = 2.0,
    max_samples: int = 41,
) -> tuple[np.ndarray, np.ndarray]:
    """Samples along each point's ray and their weights, one Gaussian in range per point.

    Point ``i`` at range ``r`` from its camera centre with relative sigma ``s`` becomes the
    samples at ranges ``r + k·d`` for ``|k·d| <= reach·s·r`` (``d`` about ``step_m``, a whole
    number of steps each side, at most ``max_samples`` in all), weighted by
    ``exp(-(k·d)² / (2 (s·r)²))`` and normalised to sum to 1 per point. A point whose
    ``reach·s·r`` is under half a step stays one sample of weight 1: the paper's rule.

    Args:
        points: (N, D) NED points, metres (D = 3; the first D columns of ``centres`` apply).
        centres: (N, D) or (D,) the camera centre each point is seen from.
        sigma: (N,) relative range sigmas (``range_sigma``).
        step_m: spacing of the samples along the ray (half a grid cell: no cell is skipped).
        reach: how many sigmas each side the samples cover.
        max_samples: the most samples one point becomes (odd; the step grows beyond it).

    Returns:
        ((M, D) samples, (M,) weights), the samples of point 0 first; the weights of each
        point's samples sum to 1.
    """
    pts = np.asarray(points, np.float64)
    pts = check_shape(pts, ["N", pts.shape[1] if pts.ndim == 2 else 3], "points")
    ctr = np.broadcast_to(np.asarray(centres, np.float64), pts.shape)
    sig = check_shape(np.asarray(sigma, np.float64), [len(pts)], "sigma")
    ray = pts - ctr
    rng = np.linalg.norm(ray, axis=1)
    half = reach * sig * rng  # metres each side
    half_steps = max(0, (max_samples - 1) // 2)
    k_max = np.minimum(np.floor(half / step_m + 0.5), half_steps).astype(np.int64)
    k_max[~np.isfinite(half) | (rng <= 0)] = 0
    if not k_max.any():
        return pts.copy(), np.ones(len(pts))
    d = np.where(k_max > 0, half / np.maximum(k_max, 1), 0.0)  # metres per step, per point
    counts = 2 * k_max + 1
    owner = np.repeat(np.arange(len(pts)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(owner.size) - first - k_max[owner]
    offset = k * d[owner]  # metres along the ray from the point
    s_m = np.maximum(sig[owner] * rng[owner], 1e-12)
    w = np.exp(-0.5 * (offset / s_m) ** 2)
    w = w / np.bincount(owner, weights=w, minlength=len(pts))[owner]
    unit = ray[owner] / np.maximum(rng[owner], 1e-12)[:, None]
    samples = pts[owner] + offset[:, None] * unit
    return samples, w


def in_cell_weights(
    points: np.ndarray, centres: np.ndarray, sigma: np.ndarray, cell_m: float
) -> np.ndarray:
    """(N,) the chance that each point's true range lies within half a cell of its estimate:
    ``erf(cell_m / (2 sqrt(2) sigma r))`` for a Gaussian range error of ``sigma * r`` metres at
    range ``r``; 1 where ``sigma`` is 0. The soft form of a gate on the cross speed: a point
    keeps its cell but counts only as much as it is likely to belong there.

    Args:
        points: (N, 3) NED points, metres; centres: (N, 3) or (3,) their camera centres.
        sigma: (N,) relative range sigmas (``range_sigma``); cell_m: the grid's cell size.
    """
    pts = check_shape(np.asarray(points, np.float64), ["N", 3], "points")
    sig = check_shape(np.asarray(sigma, np.float64), [len(pts)], "sigma")
    rng = np.linalg.norm(pts - np.broadcast_to(np.asarray(centres, np.float64), pts.shape),
                         axis=1)
    s_m = sig * rng
    from scipy.special import erf  # scipy comes with scikit-learn (the pipeline's cKDTree too)

    out = np.ones(len(pts))
    vague = s_m > 0
    out[vague] = erf(cell_m / (2.0 * math.sqrt(2.0) * s_m[vague]))
    return out
