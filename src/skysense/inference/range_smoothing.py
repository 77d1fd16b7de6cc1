"""Median range of image neighbours: depth noise that one track cannot see, averaged away.

A cloud's surface changes between views: its texture evolves and its blobs swell. A feature
on it slides by a few m/s in a direction of its own, and in straight flight a steady slide is
indistinguishable from parallax: the track triangulates cleanly (small reprojection error)
at a range that is off by about slide speed / airspeed (8 % at 70 kt for 3 m/s). Neighbouring
features slide in different directions, so the median range of a point's image neighbours
is far closer to the truth than its own, while the direction of its ray is exact. Each point
keeps its ray and takes that median range. Neighbours whose range differs from the point's by
more than ``gate`` (a relative share) are not counted: at a cloud's image border they belong
to another cloud in front or behind.

scipy's KD-tree finds the neighbours; the median itself is a few numpy lines (no library
offers this particular robust range smoother).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from skysense.core.checks import check_shape


def median_range(
    points: np.ndarray,
    centres: np.ndarray,
    pixels: np.ndarray,
    radius_px: float,
    min_points: int,
    gate: float,
    max_neighbours: int = 32,
) -> np.ndarray:
    """Move each point along its ray to the median range of its image neighbours.

    Args:
        points: (N, 3) triangulated NED positions, metres.
        centres: (N, 3) the centre of the camera that sees each point now, NED metres.
        pixels: (N, 2) each point's pixel position in that view (the neighbourhood).
        radius_px: neighbours lie within this distance in the image (the point included).
        min_points: fewer neighbours than this (the point included) leave the point as it is.
        gate: neighbours whose range differs by more than ``gate`` x the point's own are
            not counted (another cloud at the image border).
        max_neighbours: at most this many nearest neighbours are counted.

    Returns:
        (N, 3) the points, each on its own ray at its neighbours' median range.
    """
    pts = check_shape(np.asarray(points, float), ["N", 3], "points")
    ctr = check_shape(np.asarray(centres, float), [len(pts), 3], "centres")
    px = check_shape(np.asarray(pixels, float), [len(pts), 2], "pixels")
    if len(pts) == 0 or radius_px <= 0:
        return pts.copy()
    ray = pts - ctr
    rng = np.linalg.norm(ray, axis=1)
    k = min(max_neighbours, len(pts))
    dist, idx = cKDTree(px).query(px, k=k, distance_upper_bound=radius_px)
    dist, idx = dist.reshape(len(pts), k), idx.reshape(len(pts), k)
    found = np.isfinite(dist)  # missing neighbours come back as inf, index N
    near = np.where(found, rng[np.minimum(idx, len(pts) - 1)], np.nan)
    near[np.abs(near - rng[:, None]) > gate * rng[:, None]] = np.nan
    counted = np.isfinite(near).sum(axis=1)
    out = pts.copy()
    move = (counted >= max(min_points, 1)) & (rng > 0)
    if move.any():
        med = np.nanmedian(near[move], axis=1)
        out[move] = ctr[move] + ray[move] * (med / rng[move])[:, None]
    return out
