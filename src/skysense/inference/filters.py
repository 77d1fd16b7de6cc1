"""2D filters in the image plane (paper section 2.3.4) and the 3D outlier filter (2.3.7).

Each function is pure: it takes positions and returns a boolean keep-mask, so the pipeline
can count what every stage removes (the paper's feature losses).
"""

from __future__ import annotations

import cv2
import numpy as np

from skysense.core.checks import check_shape


def contour_filter(points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Keep features that lie on the latest segmented cloud mask.

    Args:
        points: (N, 2) pixel positions (x, y).
        mask: HxW bool cloud mask.

    Returns:
        (N,) bool keep-mask; positions outside the image are dropped too.
    """
    pts = check_shape(np.asarray(points, float), ["N", 2], "points")
    h, w = mask.shape[:2]
    xi = np.rint(pts[:, 0]).astype(np.int64)
    yi = np.rint(pts[:, 1]).astype(np.int64)
    inside = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    keep = np.zeros(len(pts), bool)
    keep[inside] = np.asarray(mask, bool)[yi[inside], xi[inside]]
    return keep


def fit_homography(
    prev: np.ndarray, cur: np.ndarray, threshold_px: float, rng: np.random.Generator | None = None
) -> tuple[np.ndarray | None, np.ndarray]:
    """RANSAC homography between two views (``cv2.findHomography``) and its inlier mask.

    Args:
        prev: (N, 2) undistorted positions in the previous sample frame.
        cur: (N, 2) undistorted positions of the same features in the current one.
        threshold_px: the RANSAC reprojection threshold.
        rng: seeds OpenCV's RANSAC so runs repeat (OpenCV keeps a global RNG; it is reseeded
            from this generator for the call).

    Returns:
        H (3, 3) or None, and (N,) bool inliers (all true when no homography could be fit).
    """
    p = check_shape(np.asarray(prev, np.float64), ["N", 2], "prev")
    c = check_shape(np.asarray(cur, np.float64), ["N", 2], "cur")
    if len(p) < 4:
        return None, np.ones(len(p), bool)
    if rng is not None:
        cv2.setRNGSeed(int(rng.integers(0, 2**31 - 1)))
    h, inliers = cv2.findHomography(
        p, c, cv2.RANSAC, float(threshold_px), maxIters=2000, confidence=0.995
    )
    if h is None or inliers is None:
        return None, np.ones(len(p), bool)
    return h, inliers.reshape(-1).astype(bool)


def homography_filter(
    prev: np.ndarray, cur: np.ndarray, threshold_px: float, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Drop mismatches by a RANSAC homography between the last two sample frames.

    The homography fits the dominant image motion; features whose transfer error exceeds
    ``threshold_px`` are mismatches (paper: 10 px in simulation, 20 px for flight data).
    With fewer than 4 pairs nothing can be tested and all are kept.

    Returns:
        (N,) bool keep-mask.
    """
    return fit_homography(prev, cur, threshold_px, rng)[1]


def cluster_filter(
    points: np.ndarray, eps_m: float, min_samples: int, quantum_m: float | None = None
) -> np.ndarray:
    """Remove isolated 3D points with DBSCAN (scikit-learn): noise points (label −1) go.

    Cloud points come in dense heaps (thousands within one ``eps``), where DBSCAN's
    neighbour lists grow quadratically. Points are therefore snapped to a grid of
    ``quantum_m`` (default ``eps_m / 4``) and each occupied grid point enters once with its
    count as ``sample_weight``; a point's verdict is its grid point's. This moves
    neighbourhood borders by at most ``quantum_m · √3 / 2``.

    Args:
        points: (N, 3) NED positions, metres.
        eps_m: DBSCAN's neighbourhood radius.
        min_samples: points (the point included) needed within ``eps_m`` for a core point.
        quantum_m: the snapping grid; 0 runs DBSCAN on the raw points.

    Returns:
        (N,) bool keep-mask.
    """
    pts = check_shape(np.asarray(points, float), ["N", 3], "points")
    if len(pts) == 0:
        return np.zeros(0, bool)
    from sklearn.cluster import DBSCAN

    q = eps_m / 4.0 if quantum_m is None else quantum_m
    if q <= 0:
        return DBSCAN(eps=eps_m, min_samples=min_samples).fit_predict(pts) >= 0
    cells, inverse, counts = np.unique(
        np.round(pts / q).astype(np.int64), axis=0, return_inverse=True, return_counts=True
    )
    labels = DBSCAN(eps=eps_m, min_samples=min_samples).fit_predict(cells * q, sample_weight=counts)
    return labels[inverse.reshape(-1)] >= 0


def grow_mask(mask: np.ndarray, px: int) -> np.ndarray:
    """A cloud mask grown by ``px`` pixels (a square structuring element, OpenCV's dilate).

    Not a keep-mask like the filters above: the mask they are applied against.

    Args:
        mask: HxW bool cloud mask.
        px: pixels to grow by; 0 returns a copy.

    Returns:
        HxW bool mask.
    """
    m = np.asarray(mask, bool)
    if px <= 0:
        return m.copy()
    k = np.ones((2 * px + 1, 2 * px + 1), np.uint8)
    return cv2.dilate(m.astype(np.uint8), k).astype(bool)
