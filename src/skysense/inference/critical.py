"""The paper's requirement as code: the critical distance to a cloud (section 2.1.1, eqs. 1–2)."""

from __future__ import annotations

import math

from skysense.core.checks import check_range

KNOT_MS = 1852.0 / 3600.0
STANDARD_GRAVITY = 9.80665  #: m/s², the conventional value


def critical_distance(
    speed_kt: float,
    max_bank_deg: float = 30.0,
    cloud_diameter_m: float = 1500.0,
    legal_distance_m: float = 0.0,
) -> float:
    """Distance to a cloud's centre at which an avoidance turn must begin, metres.

    Equation 1: the minimum turn radius ``ρ = v² / (g · tan φ_max)``; equation 2: ``ρ`` plus
    the cloud's radius, plus (as the paper's second figure adds) a legal minimum distance.
    The paper gives 980.22 m at 70 kt, 2480.22 m with a 1.5 km legal distance and 5171.89 m at
    250 kt with it; it rounds its speeds, so these agree within about 1.5 m.

    Args:
        speed_kt: airspeed, knots.
        max_bank_deg: the largest bank angle of the turn, degrees.
        cloud_diameter_m: the cloud's horizontal diameter.
        legal_distance_m: the airspace's minimum horizontal distance to clouds.
    """
    check_range(speed_kt, "speed_kt", low=0)
    check_range(max_bank_deg, "max_bank_deg", low=0, high=90, low_open=True, high_open=True)
    v = speed_kt * KNOT_MS
    rho = v * v / (STANDARD_GRAVITY * math.tan(math.radians(max_bank_deg)))
    return rho + cloud_diameter_m / 2.0 + legal_distance_m
