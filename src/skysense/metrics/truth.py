"""Where a clip's truth volumes are at a time: the scoring's knowledge, not the estimator's.

clip.yaml may say how its truth boxes move (``wind_ned``, m/s) and when ``truth.yaml`` holds
(``sim.truth_time_s``, written by a renderer). Only the scoring reads these (DESIGN.md
"Clips"): the estimator in ``skysense.inference`` knows wind only through its own
configuration, so this lives here, beside the other estimation metrics.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError


def truth_drift(extra: Mapping[str, object], source: str | Path = "clip.yaml"
                ) -> tuple[np.ndarray, float]:
    """The truth boxes' drift (m/s, NED) and the time (s) truth.yaml refers to.

    Args:
        extra: clip.yaml's keys beyond the format's (``ClipInfo.extra``).
        source: the file, for the error.

    Returns:
        ``(wind_ned, t0)``; no drift (zeros, 0) when the clip says nothing.

    Raises:
        DataError: ``wind_ned`` or ``sim.truth_time_s`` is not numeric.
    """
    wind = extra.get("wind_ned")
    sim = extra.get("sim")
    t0 = sim.get("truth_time_s", 0.0) if isinstance(sim, dict) else 0.0
    try:
        w = np.asarray(wind, float).reshape(3) if wind is not None else np.zeros(3)
        t0 = float(t0)
    except (TypeError, ValueError):
        raise DataError(f"wind_ned must be three numbers, got {wind!r}", source) from None
    return (w if np.all(np.isfinite(w)) else np.zeros(3)), t0
