"""Cloud shapes as clusters of ellipsoids ("blobs"), each cluster fitted inside a box.

A cumulus is a dome of overlapping ellipsoids with a flat-ish base and smaller "cauliflower"
bumps on its upper blobs; a stratocumulus cell is a few flattened ellipsoids. Every blob is an
ellipsoid rotated only about the vertical axis, so its axis-aligned extent is exact and a
cloud can be guaranteed to lie inside the ground-truth box it was generated for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: silhouette lumps per blob and the amplitude of each (fraction of the blob's radius)
LUMP_WAVES = 3
LUMP_AMP = 0.05


@dataclass(frozen=True)
class Blobs:
    """Ellipsoids as a struct of arrays (NED metres).

    Attributes:
        centers: (B, 3) centres at t = 0.
        axes: (B, 3) semi-axes along the rotated north, rotated east and down axes.
        yaw: (B,) rotation about the down axis, radians.
        density: (B,) extinction coefficient inside the blob, 1/m.
        obj: (B,) index of the cloud object the blob belongs to.
        phase: (B,) phase of the blob's size oscillation (cloud evolution).
        lumps: (B, LUMP_WAVES, 4) silhouette lumps: wave vector (3, in unit-sphere units) and
            phase; the silhouette radius is ``1 + sum(LUMP_AMP * sin(k · q + phase))``.
    """

    centers: np.ndarray
    axes: np.ndarray
    yaw: np.ndarray
    density: np.ndarray
    obj: np.ndarray
    phase: np.ndarray
    lumps: np.ndarray

    def __len__(self) -> int:
        return len(self.centers)

    @classmethod
    def empty(cls) -> Blobs:
        """No blobs at all (a clear-sky world)."""
        z = np.zeros((0, 3))
        return cls(
            z,
            z.copy(),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, int),
            np.zeros(0),
            np.zeros((0, LUMP_WAVES, 4)),
        )

    @classmethod
    def concat(cls, parts: list[Blobs]) -> Blobs:
        """Join several blob sets (object indices are kept as they are)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        return cls(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("centers", "axes", "yaw", "density", "obj", "phase", "lumps")
            )
        )

    def extents(self) -> np.ndarray:
        """(B, 3) half extents of each blob's axis-aligned bounding box (lumps included)."""
        return blob_half_extents(self.axes, self.yaw)


def sample_lumps(rng: np.random.Generator, n: int) -> np.ndarray:
    """Silhouette lumps for n blobs, (n, LUMP_WAVES, 4): wave vectors of 2.5-7 rad and phases."""
    d = rng.normal(size=(n, LUMP_WAVES, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    d *= rng.uniform(2.5, 7.0, (n, LUMP_WAVES, 1))
    return np.concatenate([d, rng.uniform(0, 2 * np.pi, (n, LUMP_WAVES, 1))], axis=2)


def blob_half_extents(axes: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Axis-aligned half extents (..., 3) of lumpy ellipsoids rotated about the down axis.

    The bound includes the largest possible outward lump (``1 + LUMP_WAVES * LUMP_AMP`` times
    the semi-axes), so a blob inside its box renders inside it too.
    """
    axes = np.asarray(axes) * (1.0 + LUMP_WAVES * LUMP_AMP)
    a, b, c = axes[..., 0], axes[..., 1], axes[..., 2]
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([np.hypot(cy * a, sy * b), np.hypot(sy * a, cy * b), c], axis=-1)


def _fit_offset(rng: np.random.Generator, u: float, half: float, ext: float) -> tuple[float, float]:
    """Offset along one axis for a blob of half extent ``ext`` in a box of half size ``half``.

    Returns the offset from the box centre and the scale applied to the blob (< 1 if the blob
    had to shrink to fit at all).
    """
    if ext >= half:
        return 0.0, half / ext * 0.98
    return u * (half - ext), 1.0


def _fit_blob(
    center: np.ndarray, axes: np.ndarray, yaw: float, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray | None:
    """Shrink a blob about its centre to lie inside [lo, hi]; None if the centre is outside."""
    if np.any(center <= lo) or np.any(center >= hi):
        return None
    ext = blob_half_extents(axes, np.asarray(yaw))
    room = np.minimum(center - lo, hi - center) * 0.995
    scale = float(np.min(np.minimum(room / ext, 1.0)))
    return axes * scale


def cumulus_blobs(
    rng: np.random.Generator,
    center: np.ndarray,
    size: np.ndarray,
    obj: int,
    density: float = 0.03,
    max_blobs: int = 48,
) -> Blobs:
    """A cumulus (mediocris when flat, congestus when tall) that fills, and stays inside, a box.

    Args:
        rng: source of all randomness.
        center: (3,) box centre, NED metres.
        size: (3,) box size (north, east, down extents), metres.
        obj: the object index stored on every blob.
        density: mean extinction inside blobs, 1/m.
        max_blobs: cap on the main blobs (bumps come on top, at most as many again).
    """
    center = np.asarray(center, dtype=float)
    size = np.asarray(size, dtype=float)
    half = size / 2.0
    lo, hi = center - half, center + half
    height = size[2]
    r0 = min(0.35 * np.sqrt(size[0] * size[1]), 0.7 * height, 0.5 * min(size[0], size[1]))
    rv0 = min(0.65 * r0, 0.5 * height)
    v_blob = 4.0 / 3.0 * np.pi * r0 * r0 * rv0 * 0.5
    n_main = int(np.clip(round(2.0 * size.prod() / v_blob), 6, max_blobs))
    centers, axes_l, yaws = [], [], []
    for i in range(n_main):
        z = rng.uniform() ** 1.4 if i else 0.0  # relative height of the blob centre, 0 = base
        taper = np.sqrt(max(1.0 - 0.8 * z * z, 0.05))
        rh = r0 * (1.0 - 0.45 * z) * rng.uniform(0.7, 1.1)
        ax = np.array(
            [
                rh * rng.uniform(0.85, 1.15),
                rh * rng.uniform(0.85, 1.15),
                min(rh * rng.uniform(0.55, 0.9), 0.5 * height),
            ]
        )
        yaw = rng.uniform(0, np.pi)
        ext = blob_half_extents(ax, np.asarray(yaw))
        # position: inside a disc that shrinks with height (a dome), then fitted to the box
        ang, rad = rng.uniform(0, 2 * np.pi), taper * np.sqrt(rng.uniform())
        dn, sn = _fit_offset(rng, rad * np.cos(ang), half[0], ext[0])
        de, se = _fit_offset(rng, rad * np.sin(ang), half[1], ext[1])
        ax[:2] *= min(sn, se)
        ax[2] = min(ax[2], 0.5 * height * 0.98)
        up = ax[2] + z * max(height - 2 * ax[2], 0.0)  # blob centre height above the base
        c = np.array([center[0] + dn, center[1] + de, hi[2] - up])
        fitted = _fit_blob(c, ax, yaw, lo, hi)
        if fitted is None:
            continue
        centers.append(c)
        axes_l.append(fitted)
        yaws.append(yaw)
    # cauliflower bumps on the upper blobs
    for c, ax in list(zip(centers, axes_l, strict=True)):
        upper = hi[2] - c[2] >= 0.3 * height
        for _ in range(rng.integers(1, 4) if upper else rng.integers(0, 2)):
            d = rng.normal(size=3)
            d[2] = -abs(d[2]) - (0.3 if upper else -0.2)
            d /= np.linalg.norm(d)
            r = float(np.mean(ax)) * rng.uniform(0.3, 0.45)
            bc = c + d * ax * 0.85
            fitted = _fit_blob(bc, np.array([r, r, r * 0.85]), 0.0, lo, hi)
            if fitted is not None:
                centers.append(bc)
                axes_l.append(fitted)
                yaws.append(0.0)
    n = len(centers)
    return Blobs(
        centers=np.array(centers).reshape(n, 3),
        axes=np.array(axes_l).reshape(n, 3),
        yaw=np.array(yaws, dtype=float),
        density=density * rng.uniform(0.8, 1.2, n),
        obj=np.full(n, obj, dtype=int),
        phase=rng.uniform(0, 2 * np.pi, n),
        lumps=sample_lumps(rng, n),
    )


def stratocumulus_cell(
    rng: np.random.Generator,
    center: np.ndarray,
    width: float,
    thickness: float,
    obj: int,
    density: float = 0.02,
) -> Blobs:
    """One stratocumulus cell: two to four flattened, overlapping ellipsoids around ``center``."""
    n = int(rng.integers(2, 5))
    centers = center + np.column_stack(
        [rng.uniform(-0.3, 0.3, (n, 2)) * width, rng.uniform(-0.15, 0.15, n) * thickness]
    )
    rh = width * rng.uniform(0.25, 0.45, n)
    axes = np.column_stack(
        [
            rh * rng.uniform(0.7, 1.3, n),
            rh * rng.uniform(0.7, 1.3, n),
            thickness * rng.uniform(0.3, 0.5, n),
        ]
    )
    return Blobs(
        centers,
        axes,
        rng.uniform(0, np.pi, n),
        density * rng.uniform(0.7, 1.2, n),
        np.full(n, obj, dtype=int),
        rng.uniform(0, 2 * np.pi, n),
        sample_lumps(rng, n),
    )


def blobs_box(blobs: Blobs) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned box (lo, hi) that holds every blob of ``blobs`` (at t = 0)."""
    ext = blobs.extents()
    return (blobs.centers - ext).min(axis=0), (blobs.centers + ext).max(axis=0)
