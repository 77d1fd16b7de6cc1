"""Sparse cloud occupancy grids with the paper's update rule (section 2.3.8, equations 3–4).

Cells are ``cell_m`` cubes (squares in 2D) aligned to multiples of ``cell_m`` in the clip's NED
frame. Per update, with n points in a cell, ``p_new = min(n / full_evidence_points, 1)``; a cell
with ``p_new > 0`` becomes ``min(1, p_old + gain · p_new)``, any other ``decay · p_old``.

Only cells with a probability are stored (keys and values as arrays), so memory follows the
clouds seen, not the flight's length: cells that decay below ``min_p`` are dropped, and so are
cells farther than ``extent_m`` (horizontally) from the aircraft — which also bounds the grid
when decay applies only where the camera could see.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from skysense.core.files import write_bytes_atomic
from skysense.core.limits import check_buffer, format_bytes
from skysense.inference.config import GridConfig

#: 2D display states (``grid2d_states``).
UNKNOWN, FREE, OCCLUDED, OCCUPIED = 0, 1, 2, 3
#: half-width (m) of the dense 2D window around the aircraft (``Pipeline.radar``, the report's
#: radar figure with its 20 km rings)
RADAR_HALF_EXTENT_M = 20000.0
#: peak bytes per cell of that window while it is built and drawn, measured with tracemalloc:
#: 90 with ``free_occluded_2d`` (grid2d_states' float64 maps), 73 in the report's radar figure
WINDOW_BYTES_PER_CELL = 96


def window_size(half_extent_m: float, cell_m: float) -> int:
    """Cells along each side of a dense window reaching ``half_extent_m`` around a cell."""
    return 2 * math.ceil(half_extent_m / cell_m) + 1


def check_grid_budget(
    cfg: GridConfig, source: str | Path | None = None, half_extent_m: float = RADAR_HALF_EXTENT_M
) -> None:
    """Refuse a ``cell_m`` whose dense display window would pass ``SKYSENSE_MAX_BUFFER_MB``.

    The grids themselves are sparse; the window around the aircraft is the one dense buffer
    (S x S cells, S = 2 ceil(20 km / cell_m) + 1), so it is checked before the run starts.

    Raises:
        ConfigError: naming ``source`` (the pipeline yaml, where known), the window's size and
            the budget, e.g. for ``cell_m`` 0.01: 4000001x4000001 cells need 1.4 PiB.
    """
    size = window_size(half_extent_m, cfg.cell_m)
    cells = size * size
    check_buffer(
        cells * WINDOW_BYTES_PER_CELL,
        f"grid.cell_m {cfg.cell_m:g}: the 2D grid's ±{half_extent_m / 1000:g} km window of "
        f"{size}x{size} cells ({format_bytes(WINDOW_BYTES_PER_CELL)} a cell)",
        source,
        "use a larger grid.cell_m",
    )


#: cell indices within +-2**20 of the origin (+-315,000 km at 300 m) pack into one int64
_PACK_BITS = 21
_PACK_OFFSET = 1 << (_PACK_BITS - 1)


def unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(keys, axis=0, return_inverse=True)`` for (N, 2 or 3) int64 cell keys,
    the same rows in the same (lexicographic) order, several times faster.

    NumPy's row-wise unique sorts a structured view; here each row is packed into one int64
    (21 bits per index, offset to be non-negative, so the order of the packed numbers is the
    rows' lexicographic order) and a plain 1-D unique does the work. Keys beyond the packable
    range fall back to NumPy's. Returns (M, D) rows and the (N,) index of each key's row.
    """
    k = np.asarray(keys, np.int64)
    if len(k) == 0 or k.min() < -_PACK_OFFSET or k.max() >= _PACK_OFFSET:
        uniq, inverse = np.unique(k.reshape(-1, k.shape[1]), axis=0, return_inverse=True)
        return uniq, inverse.reshape(-1)
    packed = np.zeros(len(k), np.int64)
    for col in range(k.shape[1]):
        packed = (packed << _PACK_BITS) | (k[:, col] + _PACK_OFFSET)
    _, first, inverse = np.unique(packed, return_index=True, return_inverse=True)
    return k[first], inverse.reshape(-1)


class OccupancyGrid:
    """A sparse 2D (north, east) or 3D (north, east, down) occupancy grid.

    Args:
        cfg: cell size, update rule and bounds.
        dims: 2 or 3.
    """

    def __init__(self, cfg: GridConfig, dims: int) -> None:
        if dims not in (2, 3):
            raise ValueError(f"dims must be 2 or 3, got {dims}")
        self.cfg = cfg
        self.dims = dims
        self.keys = np.zeros((0, dims), np.int64)
        self.p = np.zeros(0, np.float64)

    def __len__(self) -> int:
        return len(self.p)

    def key_of(self, points: np.ndarray) -> np.ndarray:
        """Integer cell indices (N, dims) of NED points (N, >= dims)."""
        return np.floor(np.asarray(points, float)[:, : self.dims] / self.cfg.cell_m).astype(
            np.int64
        )

    def centres(self, keys: np.ndarray | None = None) -> np.ndarray:
        """Cell centres (M, dims), metres, of ``keys`` (default: the stored cells)."""
        k = self.keys if keys is None else keys
        return (k.astype(np.float64) + 0.5) * self.cfg.cell_m

    def update(
        self,
        points: np.ndarray,
        decays: Callable[[np.ndarray], np.ndarray] | None = None,
        aircraft_ne: np.ndarray | None = None,
        weights: np.ndarray | None = None,
    ) -> None:
        """Apply one update with this iteration's points.

        Args:
            points: (N, >= dims) NED points of this iteration (after all filters).
            weights: (N,) how much of a point each one counts (``ray_spread``: the samples
                of one point's ray share its one point); None: 1 each, the paper's rule.
            decays: optional function of cell centres (M, dims) → (M,) bool: which cells
                without points decay (``None``: all of them, the paper's rule).
            aircraft_ne: the aircraft's (north, east); with it, cells farther than
                ``extent_m`` are dropped.
        """
        cfg = self.cfg
        pts = np.asarray(points, float).reshape(
            -1, np.asarray(points).shape[-1] if np.size(points) else self.dims
        )
        if len(pts):
            hit_keys, where = unique_rows(self.key_of(pts))
            w = None if weights is None else np.asarray(weights, float)
            counts = np.bincount(where, weights=w, minlength=len(hit_keys))
        else:
            hit_keys, counts = np.zeros((0, self.dims), np.int64), np.zeros(0, np.int64)
        p_new = np.minimum(counts / cfg.full_evidence_points, 1.0)
        # Join stored and hit cells: index of every hit key among the stored ones (or new).
        uniq, inverse = unique_rows(np.concatenate([self.keys, hit_keys]))
        p_old = np.zeros(len(uniq))
        p_old[inverse[: len(self.keys)]] = self.p
        hit = np.zeros(len(uniq), bool)
        gain = np.zeros(len(uniq))
        hit[inverse[len(self.keys) :]] = True
        gain[inverse[len(self.keys) :]] = p_new
        p = p_old.copy()
        p[hit] = np.minimum(1.0, p_old[hit] + cfg.gain * gain[hit])
        miss = ~hit
        if decays is None:
            p[miss] = cfg.decay * p_old[miss]
        elif miss.any():
            d = np.asarray(decays(self.centres(uniq[miss])), bool)
            idx = np.flatnonzero(miss)
            p[idx[d]] = cfg.decay * p_old[idx[d]]
        keep = p >= cfg.min_p
        if aircraft_ne is not None:
            c = self.centres(uniq)[:, :2]
            keep &= np.linalg.norm(c - np.asarray(aircraft_ne, float)[:2], axis=1) <= cfg.extent_m
        self.keys, self.p = uniq[keep], p[keep]

    def occupied(self) -> tuple[np.ndarray, np.ndarray]:
        """Keys (M, dims) and probabilities (M,) of the cells above the occupancy threshold."""
        m = self.p > self.cfg.occupied
        return self.keys[m], self.p[m]

    def dense_window(
        self, centre_ne: np.ndarray, half_extent_m: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """A dense (north, east) window of a 2D grid around a point, for display.

        Returns:
            probabilities (S, S), row = north index, column = east index, and the key (2,)
            of the window's [0, 0] cell.
        """
        if self.dims != 2:
            raise ValueError("dense_window needs a 2D grid")
        size = window_size(half_extent_m, self.cfg.cell_m)
        n = size // 2
        k0 = np.floor(np.asarray(centre_ne, float)[:2] / self.cfg.cell_m).astype(np.int64) - n
        out = np.zeros((size, size))
        rel = self.keys - k0
        inside = np.all((rel >= 0) & (rel < size), axis=1)
        out[rel[inside, 0], rel[inside, 1]] = self.p[inside]
        return out, k0


def grid2d_states(
    prob: np.ndarray,
    k0: np.ndarray,
    cell_m: float,
    aircraft_ne: np.ndarray,
    heading_rad: float,
    hfov_rad: float,
    max_range_m: float,
    occupied: float,
    free_and_occluded: bool,
) -> np.ndarray:
    """Display states of a dense 2D window: unknown, free, occluded or occupied.

    A cell is in view when its azimuth lies within half the horizontal field of view of the
    camera's heading and its centre within ``max_range_m``; it is occluded when an occupied
    cell nearer the aircraft covers its azimuth (a cloud hides what is behind it). Without
    ``free_and_occluded`` (the paper's grids) only occupied cells are marked.

    Returns:
        (S, S) int8 codes UNKNOWN, FREE, OCCLUDED, OCCUPIED.
    """
    size = prob.shape[0]
    state = np.full(prob.shape, UNKNOWN, np.int8)
    occ = prob > occupied
    state[occ] = OCCUPIED
    if not free_and_occluded:
        return state
    ii, jj = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    cn = (k0[0] + ii + 0.5) * cell_m - aircraft_ne[0]
    ce = (k0[1] + jj + 0.5) * cell_m - aircraft_ne[1]
    rng = np.hypot(cn, ce)
    az = np.arctan2(ce, cn)
    daz = np.angle(np.exp(1j * (az - heading_rad)))
    in_view = (np.abs(daz) <= hfov_rad / 2.0) & (rng <= max_range_m)
    occluded = np.zeros(prob.shape, bool)
    if occ.any():
        o_rng, o_az = rng[occ], az[occ]
        o_half = np.arctan2(cell_m / 2.0, np.maximum(o_rng, 1.0))  # angular half-width of the cell
        for r, a, h in zip(o_rng, o_az, o_half, strict=True):
            occluded |= (rng > r + cell_m / 2.0) & (np.abs(np.angle(np.exp(1j * (az - a)))) <= h)
    state[in_view & ~occ] = FREE
    state[in_view & occluded & ~occ] = OCCLUDED
    return state


def octree(keys: np.ndarray, p: np.ndarray, cell_m: float) -> object | None:
    """A 3D grid as an octomap ``OcTree`` (octomap-python), ENU axes as OctoMap tools expect.

    Cell centres go from NED (north, east, down) to ENU (east, north, up); 300 m cells stay
    aligned because OctoMap's voxels are multiples of the resolution as ours are. The
    clamping is widened so each cell's probability survives in ``.ot``.

    Returns:
        The tree; None when the binding is not importable.
    """
    try:
        import octomap
    except ImportError:
        return None
    tree = octomap.OcTree(float(cell_m))
    tree.setClampingThresMin(1e-3)
    tree.setClampingThresMax(1.0 - 1e-3)
    centres = (np.asarray(keys, np.float64) + 0.5) * cell_m
    for c, prob in zip(centres, np.clip(np.asarray(p, float), 1e-3, 1 - 1e-3), strict=True):
        enu = np.array([c[1], c[0], -c[2]])
        tree.updateNode(enu, float(np.log(prob / (1.0 - prob))), lazy_eval=True)
    tree.updateInnerOccupancy()
    return tree


def write_octomap(
    keys: np.ndarray, p: np.ndarray, cell_m: float, path_bt: str, path_ot: str | None
) -> bool:
    """Write a 3D grid as OctoMap files (``octree``): ``.bt`` keeps occupied/free only, ``.ot``
    each cell's probability.

    Returns:
        True when written; False when the binding is not importable.

    Raises:
        WriteError: the system refused the write (a full disk, say); the file is not left
            half-written.
    """
    tree = octree(keys, p, cell_m)
    if tree is None:
        return False
    # The binding gives the bytes and core.files writes them: given a file name, OctoMap's
    # C++ stream only printed a warning and returned False on a full disk, and a run went on
    # with a truncated grid.bt. .ot first: writeBinary turns the tree into max-likelihood (0/1).
    if path_ot is not None:
        write_bytes_atomic(path_ot, tree.write())
    write_bytes_atomic(path_bt, tree.writeBinary())
    return True
