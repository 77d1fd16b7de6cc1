"""Geodetic (WGS84) <-> ECEF <-> local NED, through pymap3d."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class GeoOrigin:
    """The origin of a local NED frame: latitude, longitude (deg) and ellipsoidal height (m)."""

    lat: float
    lon: float
    alt: float


def geodetic_to_ned(
    lat: np.ndarray, lon: np.ndarray, alt: np.ndarray, origin: GeoOrigin
) -> np.ndarray:
    """Geodetic coordinates (deg, deg, m) to NED metres at ``origin``; returns shape (..., 3)."""
    n, e, d = pymap3d.geodetic2ned(lat, lon, alt, origin.lat, origin.lon, origin.alt)
    return np.stack(np.broadcast_arrays(n, e, d), axis=-1).astype(float)


def ned_to_geodetic(
    ned: np.ndarray, origin: GeoOrigin
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NED metres (..., 3) at ``origin`` to geodetic latitude, longitude (deg) and height (m)."""
    ned = np.asarray(ned, dtype=float)
    return pymap3d.ned2geodetic(
        ned[..., 0], ned[..., 1], ned[..., 2], origin.lat, origin.lon, origin.alt
    )


def geodetic_to_ecef(lat: np.ndarray, lon: np.ndarray, alt: np.ndarray) -> np.ndarray:
    """Geodetic (deg, deg, m) to ECEF metres, shape (..., 3)."""
    x, y, z = pymap3d.geodetic2ecef(lat, lon, alt)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1).astype(float)


def ecef_to_geodetic(ecef: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF metres (..., 3) to geodetic latitude, longitude (deg) and height (m)."""
    ecef = np.asarray(ecef, dtype=float)
    return pymap3d.ecef2geodetic(ecef[..., 0], ecef[..., 1], ecef[..., 2])


def ecef_to_ned(ecef: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """ECEF metres (..., 3) to NED metres at ``origin``."""
    ecef = np.asarray(ecef, dtype=float)
    n, e, d = pymap3d.ecef2ned(
        ecef[..., 0], ecef[..., 1], ecef[..., 2], origin.lat, origin.lon, origin.alt
    )
    return np.stack(np.broadcast_arrays(n, e, d), axis=-1).astype(float)


def ned_to_ecef(ned: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """NED metres (..., 3) at ``origin`` to ECEF metres."""
    ned = np.asarray(ned, dtype=float)
    x, y, z = pymap3d.ned2ecef(
        ned[..., 0], ned[..., 1], ned[..., 2], origin.lat, origin.lon, origin.alt
    )
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1).astype(float)
