"""The paper's figures for one run (matplotlib, Agg, PNG), drawn from the run folder's data.

Figure 3a: the 2D grid as an aircraft-fixed polar display like a weather radar; figure 8:
features and density over time; figure 9: losses per stage; figure 10: occupied cells inside
and outside the truth against distance; figure 11: 3D snapshots with the truth boxes;
figure 12: outlier distance bins; and skysense's own wind figure (issue 12). Every function
takes plain arrays and returns a Figure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

ORANGE = "#f5a142"
LOSS_COLUMNS = (
    ("lost_untrackable", "untrackable", "tab:red"),
    ("lost_contour", "contour filter", "gold"),
    ("lost_duplicate", "duplicates", "tab:brown"),
    ("lost_ransac", "homography RANSAC", "tab:green"),
    ("lost_reprojection", "reprojection error", "tab:orange"),
    ("lost_implausible", "implausible", "magenta"),
    ("lost_cluster", "DBSCAN", "tab:cyan"),
)
BIN_COLUMNS = (
    ("outlier_0_250", "0–250 m"),
    ("outlier_251_500", "251–500 m"),
    ("outlier_501_1000", "501–1000 m"),
    ("outlier_1001_2000", "1001–2000 m"),
    ("outlier_2001_5000", "2001–5000 m"),
    ("outlier_gt_5000", "> 5000 m"),
)


def _col(rows: Sequence[Mapping[str, float]], key: str) -> np.ndarray:
    return np.array([float(r.get(key, math.nan)) for r in rows], float)


def has_column(rows: Sequence[Mapping[str, float]], key: str) -> bool:
    """Whether any iteration has a finite value in column ``key``."""
    return bool(rows) and np.isfinite(_col(rows, key)).any()


def radar_figure(
    p2d: np.ndarray,
    state2d: np.ndarray,
    k0: np.ndarray,
    cell_m: float,
    aircraft_ne: np.ndarray,
    heading_rad: float,
    occupied: float,
    title: str = "",
    range_km: float = 20.0,
) -> Figure:
    """The 2D grid around the aircraft, nose up, like a weather radar (paper figure 3a).

    Free cells white, occluded or outside-the-view cells orange, clouds in blues by
    probability; range rings every 5 km. Without free/occluded states (the paper's grids) the
    background is grey: nothing is known about cells without clouds.
    """
    fig = plt.figure(figsize=(6.2, 6.2))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    has_states = bool(np.any((state2d == 1) | (state2d == 2)))
    ax.set_facecolor(ORANGE if has_states else "#dddddd")
    sel = _cells_within(p2d.shape[0], k0, cell_m, aircraft_ne, range_km)
    free = sel & (state2d == 1)
    if free.any():
        # edges in the face colour close the hairline gaps anti-aliasing leaves between cells
        ax.add_collection(_cell_squares(free, k0, cell_m, aircraft_ne, heading_rad, "white"))
    occ = sel & (p2d > occupied)
    if occ.any():
        colors = plt.get_cmap("Blues")(
            0.35 + 0.65 * np.clip((p2d[occ] - occupied) / (1 - occupied), 0, 1)
        )
        squares = _cell_squares(occ, k0, cell_m, aircraft_ne, heading_rad, colors)
        squares.set_zorder(3)
        ax.add_collection(squares)
    ax.set_ylim(0, range_km)
    ax.set_yticks(np.arange(5, range_km + 0.1, 5))
    ax.set_yticklabels([f"{v:.0f} km" for v in np.arange(5, range_km + 0.1, 5)], fontsize=8)
    ax.grid(True, color="0.4", linewidth=0.6)
    ax.plot([0], [0], marker="^", color="k", markersize=9)
    sm = plt.cm.ScalarMappable(
        cmap=ListedColormap(plt.get_cmap("Blues")(np.linspace(0.35, 1, 64))),
        norm=plt.Normalize(occupied, 1.0),
    )
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.08, label="cloud probability")
    ax.set_title(title or "2D cloud occupancy grid (aircraft-fixed, nose up)", fontsize=10)
    return fig


def _cells_within(
    size: int, k0: np.ndarray, cell_m: float, aircraft_ne: np.ndarray, range_km: float
) -> np.ndarray:
    """(size, size) bool: the cells whose centre lies within ``range_km`` of the aircraft."""
    centre = (np.arange(size) + 0.5) * cell_m
    dn = k0[0] * cell_m + centre[:, None] - aircraft_ne[0]
    de = k0[1] * cell_m + centre[None, :] - aircraft_ne[1]
    return np.hypot(dn, de) <= range_km * 1000.0


def _cell_squares(
    cells: np.ndarray,
    k0: np.ndarray,
    cell_m: float,
    aircraft_ne: np.ndarray,
    heading_rad: float,
    color: object,
) -> PolyCollection:
    """The selected cells as one collection of squares in polar (bearing, km) coordinates.

    A polar axis maps range linearly, so a grid cell is a square of constant size on the
    display, turned by its bearing: its four corners, joined by straight lines (the polar
    transform does not bend a collection's paths, and a corner's angle counts modulo 2 pi),
    draw it exactly. One collection draws the
    thousands of cells of a grid in a fraction of the time one bar patch per cell takes.
    """
    ii, jj = np.nonzero(cells)
    corners_n = (k0[0] + ii[:, None] + np.array([0, 0, 1, 1])) * cell_m - aircraft_ne[0]
    corners_e = (k0[1] + jj[:, None] + np.array([0, 1, 1, 0])) * cell_m - aircraft_ne[1]
    bearing = np.arctan2(corners_e, corners_n) - heading_rad
    rng_km = np.hypot(corners_n, corners_e) / 1000.0
    return PolyCollection(
        np.stack([bearing, rng_km], axis=-1), facecolors=color, edgecolors=color, linewidths=0.8
    )


def features_figure(rows: Sequence[Mapping[str, float]]) -> Figure:
    """Detected and tracked features and the feature density over time (paper figure 8)."""
    t = _col(rows, "t")
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a.plot(t, _col(rows, "features"), label="features (detected + tracked)", color="tab:blue")
    a.plot(t, _col(rows, "features_detected"), label="detected", color="tab:green", linewidth=0.8)
    a.plot(t, _col(rows, "features_tracked"), label="tracked", color="tab:red", linewidth=0.8)
    a.set_ylabel("features")
    a.legend(fontsize=8)
    b.plot(t, _col(rows, "density"), color="tab:blue")
    b.set_ylabel("features per segmented pixel")
    b.set_xlabel("time [s]")
    fig.suptitle("Features and feature density")
    fig.tight_layout()
    return fig


def losses_figure(rows: Sequence[Mapping[str, float]]) -> Figure:
    """Feature losses per stage over time (paper figure 9)."""
    t = _col(rows, "t")
    fig, ax = plt.subplots(figsize=(8, 4.5))
    total = np.zeros(len(rows))
    for key, label, color in LOSS_COLUMNS:
        if not has_column(rows, key):
            continue
        v = np.nan_to_num(_col(rows, key))
        total += v
        ax.plot(t, v, label=label, color=color, linewidth=0.9)
    ax.plot(t, total, label="total", color="tab:blue", linewidth=1.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("features lost per iteration")
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("Feature losses per stage")
    fig.tight_layout()
    return fig


def inside_outside_figure(rows: Sequence[Mapping[str, float]]) -> Figure:
    """Occupied cells inside (solid) and outside (dashed) the truth against distance (figure 10)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if has_column(rows, "dist_nearest_cloud_m"):
        d = _col(rows, "dist_nearest_cloud_m") / 1000.0
        ax.plot(d, _col(rows, "inside_cells"), color="tab:red", label="inside truth")
        ax.plot(
            d, _col(rows, "outside_cells"), color="tab:red", linestyle="--", label="outside truth"
        )
        ax.invert_xaxis()
        ax.set_xlabel("distance to the nearest cloud centre [km]")
        ax.legend(fontsize=8)
    else:
        ax.plot(
            _col(rows, "t"),
            _col(rows, "occupied_cells"),
            color="tab:red",
            label="occupied (no truth)",
        )
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=8)
    ax.set_ylabel("occupied cells")
    ax.set_title("Occupied cells inside and outside the cloud ground-truth volumes")
    fig.tight_layout()
    return fig


def outliers_figure(rows: Sequence[Mapping[str, float]]) -> Figure:
    """Outside cells by distance to the nearest truth volume (paper figure 12)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if has_column(rows, "dist_nearest_cloud_m"):
        d = _col(rows, "dist_nearest_cloud_m") / 1000.0
        ax.plot(
            d, _col(rows, "outside_cells"), color="tab:blue", linestyle="--", label="all outside"
        )
        colors = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(BIN_COLUMNS)))
        for (key, label), col in zip(BIN_COLUMNS, colors, strict=True):
            ax.plot(d, _col(rows, key), color=col, label=label, linewidth=0.9)
        ax.invert_xaxis()
        ax.legend(fontsize=8, ncol=2)
    else:
        ax.text(
            0.5,
            0.5,
            "no truth.yaml: no outlier distances",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
    ax.set_xlabel("distance to the nearest cloud centre [km]")
    ax.set_ylabel("occupied cells outside the truth")
    ax.set_title("Outlier distances to the nearest truth volume")
    fig.tight_layout()
    return fig


def wind_figure(rows: Sequence[Mapping[str, float]]) -> Figure:
    """The wind removed per iteration (estimated or given) against the clouds' true drift
    (skysense's own figure; issue 12): north and east, m/s. No uncertainty band: iterations.csv
    keeps only the largest horizontal sigma, which in straight flight is the unobserved
    along-track one and would misstate the cross-track axis."""
    t = _col(rows, "t")
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, axis, name in zip(axes, "ne", ("north", "east"), strict=True):
        ax.plot(t, _col(rows, f"wind_{axis}_ms"), color="tab:blue",
                label="removed (estimated or given)")
        if has_column(rows, f"true_wind_{axis}"):
            ax.plot(t, _col(rows, f"true_wind_{axis}"), color="black", linewidth=0.9,
                    linestyle="--", label="true drift of the nearest cloud")
        ax.set_ylabel(f"{name} [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Wind removed from the clouds' motion")
    fig.tight_layout()
    return fig


def _box_edges(lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    c = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    edges = [
        (0, 1),
        (0, 2),
        (0, 4),
        (1, 3),
        (1, 5),
        (2, 3),
        (2, 6),
        (3, 7),
        (4, 5),
        (4, 6),
        (5, 7),
        (6, 7),
    ]
    return [c[[a, b]] for a, b in edges]


def snapshots_figure(
    snaps: Sequence[Mapping[str, np.ndarray]],
    cell_m: float,
    truth_lo: np.ndarray | None,
    truth_hi: np.ndarray | None,
) -> Figure:
    """3D grid snapshots: occupied cells green, truth boxes red, the aircraft black (figure 11).

    Axes are east, north and height (−down), kilometres.
    """
    n = max(len(snaps), 1)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=(5.2 * cols, 4.8 * rows))
    for i, s in enumerate(snaps):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        keys = np.asarray(s["keys3d"]).reshape(-1, 3)
        cen = (keys + 0.5) * cell_m / 1000.0
        if len(cen):
            ax.scatter(
                cen[:, 1],
                cen[:, 0],
                -cen[:, 2],
                c=np.asarray(s["p3d"]),
                cmap="Greens",
                vmin=0.3,
                vmax=1.0,
                marker="s",
                s=14,
                depthshade=False,
            )
        if truth_lo is not None:
            for lo, hi in zip(truth_lo / 1000.0, truth_hi / 1000.0, strict=True):
                for e in _box_edges(lo, hi):
                    ax.plot(e[:, 1], e[:, 0], -e[:, 2], color="red", linewidth=1.0)
        c = np.asarray(s["C"]) / 1000.0
        ax.scatter([c[1]], [c[0]], [-c[2]], color="k", marker="^", s=30)
        lims = [ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()]
        spans = [max(b - a, 0.3) for a, b in lims]
        ax.set_box_aspect((spans[0], spans[1], spans[2] * 2.0))  # true scale, height doubled
        ax.set_xlabel("east [km]")
        ax.set_ylabel("north [km]")
        ax.set_zlabel("up [km]")
        d = float(s["dist_m"])
        sub = f", {d / 1000:.1f} km to nearest cloud" if math.isfinite(d) else ""
        ax.set_title(f"{s['label']}{sub}\n{len(cen)} occupied cells", fontsize=9)
        ax.view_init(elev=20, azim=-120)
    fig.tight_layout()
    return fig
