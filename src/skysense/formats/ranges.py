"""The physically possible ranges of a pose, shared by clip.yaml's origin and meta.csv's rows.

Generous on purpose: they catch a swapped column, a unit mistake or a corrupt cell (latitude
95, altitude 1e30), not an unusual flight.
"""

from __future__ import annotations

import math

LAT_RANGE_DEG = (-90.0, 90.0)
LON_RANGE_DEG = (-180.0, 360.0)  #: 0..360 east is a common convention too
ALT_RANGE_M = (-1000.0, 100_000.0)  #: ellipsoidal height: below the Dead Sea to near space
#: attitude (body relative to NED) and gimbal angles, deg
ANGLE_RANGES_DEG = {
    "roll": (-180.0, 180.0),
    "pitch": (-90.0, 90.0),
    "yaw": (-360.0, 360.0),
    "pan": (-360.0, 360.0),
    "tilt": (-180.0, 180.0),
    "gimbal_roll": (-180.0, 180.0),
}
#: every range-checked meta.csv column
META_RANGES = {"lat": LAT_RANGE_DEG, "lon": LON_RANGE_DEG, "alt": ALT_RANGE_M, **ANGLE_RANGES_DEG}


def out_of_range(name: str, value: float, bounds: tuple[float, float]) -> str | None:
    """A message when a finite ``value`` lies outside ``bounds``; None when it is inside or NaN."""
    lo, hi = bounds
    if not math.isfinite(value) and not math.isnan(value):
        return f"{name} {value} is not finite"
    if math.isfinite(value) and not lo <= value <= hi:
        return f"{name} {value:g} is outside [{lo:g}, {hi:g}]"
    return None
