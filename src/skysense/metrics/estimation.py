"""Estimation metrics: occupied cells against the cloud ground-truth volumes (paper section 3.2).

A cell is *inside* when its cube intersects a truth box; an outside cell's distance to the
truth is from its centre to the nearest point of the nearest box, binned as the paper's
figure 12 does. Pooled shares are computed over sample frames in a distance range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

#: the outlier distance bins (m) and their iterations.csv column names.
OUTLIER_BINS: tuple[tuple[str, float, float], ...] = (
    ("outlier_0_250", 0.0, 250.0),
    ("outlier_251_500", 250.0, 500.0),
    ("outlier_501_1000", 500.0, 1000.0),
    ("outlier_1001_2000", 1000.0, 2000.0),
    ("outlier_2001_5000", 2000.0, 5000.0),
    ("outlier_gt_5000", 5000.0, math.inf),
)
RELIABLE_SHARE = 0.9  #: an estimate is reliable when more than this share of cells is inside


def cells_vs_truth(
    centres: np.ndarray, cell_m: float, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Classify cells against truth boxes.

    Args:
        centres: (M, 3) NED cell centres.
        cell_m: the cells' edge length.
        lo: (K, 3) box minimum corners.
        hi: (K, 3) box maximum corners.

    Returns:
        inside (M,) bool, and distance (M,) from each centre to the nearest box (0 inside a
        box; inf when there are no boxes).
    """
    c = np.asarray(centres, float).reshape(-1, 3)
    lo = np.asarray(lo, float).reshape(-1, 3)
    hi = np.asarray(hi, float).reshape(-1, 3)
    if len(lo) == 0:
        return np.zeros(len(c), bool), np.full(len(c), math.inf)
    h = cell_m / 2.0
    inter = np.all((c[:, None] + h >= lo[None]) & (c[:, None] - h <= hi[None]), axis=2)  # (M, K)
    gap = np.maximum(np.maximum(lo[None] - c[:, None], c[:, None] - hi[None]), 0.0)
    dist = np.linalg.norm(gap, axis=2).min(axis=1)
    return inter.any(axis=1), dist


#: ``points_along_rays`` codes: inside a box, short of every box its ray meets, beyond one, or
#: on a ray that meets none.
INSIDE, NEAR, FAR, BESIDE = 0, 1, 2, 3


def points_along_rays(
    points: np.ndarray, centre: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where each point lies along its ray from the camera against the truth boxes.

    A triangulated cloud feature sits on a volume's front surface, so a range error shows only
    one way in the cell scores: a point too far still falls inside the volume (until it passes
    the back), a point too near falls in front of it. This tells the two apart: the slab test
    (Kay & Kajiya 1986) finds where the ray from ``centre`` through each point enters and leaves
    each box.

    Args:
        points: (N, 3) NED points; centre: (3,) the camera centre; lo, hi: (K, 3) box corners.

    Returns:
        codes (N,) ``INSIDE``, ``NEAR`` (nearer than the first box its ray enters), ``FAR``
        (not inside, beyond a box's exit) or ``BESIDE`` (the ray meets no box); and (N,) the
        relative error: ``1 − r / entry`` for NEAR, ``r / exit − 1`` for FAR (the last exit
        before the point), 0 for INSIDE and NaN for BESIDE.
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    lo = np.asarray(lo, float).reshape(-1, 3)
    hi = np.asarray(hi, float).reshape(-1, 3)
    centre = np.asarray(centre, float).reshape(3)
    ray = pts - centre
    rng = np.linalg.norm(ray, axis=1)
    u = ray / np.maximum(rng, 1e-12)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo[None] - centre) / u[:, None]  # (N, K, 3)
        t2 = (hi[None] - centre) / u[:, None]
    # an axis the ray runs parallel to: all of it if the centre is within the slab, else none
    par = u[:, None] == 0
    within = (centre >= lo[None]) & (centre <= hi[None])
    t_in = np.where(par, np.where(within, -np.inf, np.inf), np.minimum(t1, t2)).max(axis=2)
    t_out = np.where(par, np.where(within, np.inf, -np.inf), np.maximum(t1, t2)).min(axis=2)
    hit = (t_out >= t_in) & (t_out > 0)
    inside = np.any(np.all((pts[:, None] >= lo[None]) & (pts[:, None] <= hi[None]), axis=2),
                    axis=1)
    entry = np.where(hit, np.maximum(t_in, 0.0), np.inf).min(axis=1)
    passed = hit & (t_out < rng[:, None])
    last_exit = np.where(passed, t_out, -np.inf).max(axis=1)
    codes = np.full(len(pts), BESIDE)
    err = np.full(len(pts), np.nan)
    near = ~inside & hit.any(axis=1) & (rng < entry)
    far = ~inside & ~near & passed.any(axis=1)
    codes[inside], err[inside] = INSIDE, 0.0
    codes[near], err[near] = NEAR, 1.0 - rng[near] / entry[near]
    codes[far], err[far] = FAR, rng[far] / last_exit[far] - 1.0
    return codes, err


def outlier_bins(distances: np.ndarray) -> dict[str, int]:
    """Count outside cells per distance bin (0–250, 251–500, … , over 5000 m)."""
    d = np.asarray(distances, float)
    return {
        name: int((((d > lo) | (lo == 0.0)) & (d <= hi)).sum()) for name, lo, hi in OUTLIER_BINS
    }


def nearest_centre_distance(point: np.ndarray, centres: np.ndarray) -> float:
    """Distance from a point (3,) to the nearest truth cloud centre; NaN without clouds."""
    c = np.asarray(centres, float).reshape(-1, 3)
    if len(c) == 0:
        return math.nan
    return float(np.linalg.norm(c - np.asarray(point, float), axis=1).min())


def _reliable(row: Mapping[str, float]) -> bool:
    occ = row["inside_cells"] + row["outside_cells"]
    return bool(occ > 0 and row["inside_cells"] / occ > RELIABLE_SHARE)


def _pooled_share(rows: Sequence[Mapping[str, float]], keep) -> float | None:
    ins = sum(r["inside_cells"] for r in rows if keep(r["dist_nearest_cloud_m"]))
    occ = sum(
        r["inside_cells"] + r["outside_cells"] for r in rows if keep(r["dist_nearest_cloud_m"])
    )
    return float(ins / occ) if occ else None


def inside_share_by_km(
    rows: Sequence[Mapping[str, float]], max_km: float = 10.0
) -> dict[int, float]:
    """Pooled inside share per 1 km bin of distance to the nearest cloud, nearer than ``max_km``.

    Bin ``k`` holds the sample frames with ``k <= distance / 1 km < k + 1``; bins without
    occupied cells are left out (nothing to score there, not a failure of the share).
    """
    out: dict[int, float] = {}
    for k in range(math.ceil(max_km)):
        share = _pooled_share(rows, lambda d, k=k: k * 1000.0 <= d < min(k + 1, max_km) * 1000.0)
        if share is not None:
            out[k] = share
    return out


def _horizontal_wind_error(row: Mapping[str, float]) -> float | None:
    """|estimated − true| horizontal wind of one iteration (m/s); None where either is missing."""
    vals = [float(row.get(k, math.nan)) for k in
            ("wind_n_ms", "wind_e_ms", "true_wind_n", "true_wind_e")]
    if not all(math.isfinite(v) for v in vals):
        return None
    return float(math.hypot(vals[0] - vals[2], vals[1] - vals[3]))


def wind_error_at(
    rows: Sequence[Mapping[str, float]], distance_m: float = 8000.0
) -> float | None:
    """Horizontal error (m/s) of the wind the pipeline removed, against the clouds' true drift,
    on the first sample frame at or inside ``distance_m`` of the nearest cloud.

    Uses the iterations.csv columns ``wind_n_ms``/``wind_e_ms`` and ``true_wind_n``/
    ``true_wind_e``; None when either is missing there (no estimate, or no truth motion).
    """
    for r in rows:
        d = float(r.get("dist_nearest_cloud_m", math.nan))
        if math.isfinite(d) and d <= distance_m:
            return _horizontal_wind_error(r)
    return None


def wind_error_rms(
    rows: Sequence[Mapping[str, float]], near_m: float = 5000.0, far_m: float = 11000.0
) -> float | None:
    """Root mean square of the same error over the frames whose nearest cloud is within
    [near_m, far_m]: a steadier reading of the filter than one frame's (None without any)."""
    errs = [
        e for r in rows
        if near_m <= float(r.get("dist_nearest_cloud_m", math.nan)) <= far_m
        and (e := _horizontal_wind_error(r)) is not None
    ]
    return math.sqrt(sum(e * e for e in errs) / len(errs)) if errs else None


def estimation_summary(
    rows: Sequence[Mapping[str, float]], critical_m: float | None
) -> dict[str, float | bool | None]:
    """The truth metrics of a run from its iterations (DESIGN.md "Runs", ``metrics.json``).

    Args:
        rows: per sample frame ``dist_nearest_cloud_m``, ``inside_cells``, ``outside_cells`` and
            the outlier bins, in time order.
        critical_m: the critical distance for the clip's speed (None: no margin).

    Returns:
        ``first_inside_m`` (distance to the nearest cloud centre when the first occupied cell
        inside a truth volume appeared), ``inside_share_lt7km``, ``inside_share_gt11km``,
        ``outliers_gt1km_share`` (outside cells over 1 km from any volume over all outside
        cells, pooled), ``reliable_from_m`` (the largest distance from which on every sample frame
        until the critical distance had occupied cells with more than 90 % inside; if the
        frame at the critical distance was not reliable, the distance of the first reliable
        frame after it), ``reliable_before_critical``
        and ``margin_m`` (``reliable_from_m`` minus the critical distance; negative when the
        estimate became reliable only inside it), ``inside_share_by_km`` (``inside_share_by_km``
        below 10 km, keys "0" … "9") and its worst bin ``inside_share_worst_bin_lt10km``, and
        ``wind_error_at_8km_ms`` (``wind_error_at``), and ``outliers_gt1km_of_occupied`` (the
        cells over 1 km from any volume over all occupied cells, pooled: with few outside
        cells, ``outliers_gt1km_share`` swings on a handful). Values are None where undefined.
    """
    rows = [r for r in rows if math.isfinite(float(r.get("dist_nearest_cloud_m", math.nan)))]
    out: dict[str, float | bool | None] = dict.fromkeys(
        (
            "first_inside_m",
            "inside_share_lt7km",
            "inside_share_gt11km",
            "outliers_gt1km_share",
            "reliable_from_m",
            "reliable_before_critical",
            "margin_m",
            "inside_share_worst_bin_lt10km",
            "wind_error_at_8km_ms",
            "outliers_gt1km_of_occupied",
        )
    )
    out["inside_share_by_km"] = {}
    if not rows:
        return out
    bins = inside_share_by_km(rows, 10.0)
    out["inside_share_by_km"] = {str(k): v for k, v in bins.items()}
    out["inside_share_worst_bin_lt10km"] = min(bins.values()) if bins else None
    out["wind_error_at_8km_ms"] = wind_error_at(rows, 8000.0)
    first = next((r for r in rows if r["inside_cells"] > 0), None)
    out["first_inside_m"] = float(first["dist_nearest_cloud_m"]) if first else None
    out["inside_share_lt7km"] = _pooled_share(rows, lambda d: d < 7000.0)
    out["inside_share_gt11km"] = _pooled_share(rows, lambda d: d > 11000.0)
    far = sum(r["outlier_1001_2000"] + r["outlier_2001_5000"] + r["outlier_gt_5000"] for r in rows)
    outside = sum(r["outside_cells"] for r in rows)
    out["outliers_gt1km_share"] = float(far / outside) if outside else None
    occupied = outside + sum(r["inside_cells"] for r in rows)
    out["outliers_gt1km_of_occupied"] = float(far / occupied) if occupied else None
    # The approach ends where the distance is smallest; reliability is judged on the way in.
    dists = np.array([float(r["dist_nearest_cloud_m"]) for r in rows])
    approach = rows[: int(np.argmin(dists)) + 1]
    crit = 0.0 if critical_m is None else float(critical_m)
    pre = [r for r in approach if float(r["dist_nearest_cloud_m"]) >= crit]
    post = [r for r in approach if float(r["dist_nearest_cloud_m"]) < crit]
    reliable_from = None
    if pre and _reliable(pre[-1]):
        i = len(pre) - 1
        while i > 0 and _reliable(pre[i - 1]):
            i -= 1
        reliable_from = float(pre[i]["dist_nearest_cloud_m"])
    else:
        late = next((r for r in post if _reliable(r)), None)
        reliable_from = float(late["dist_nearest_cloud_m"]) if late else None
    out["reliable_from_m"] = reliable_from
    if critical_m is not None and reliable_from is not None:
        out["margin_m"] = reliable_from - critical_m
        out["reliable_before_critical"] = bool(reliable_from >= critical_m)
    elif critical_m is not None:
        out["reliable_before_critical"] = False
    return out
