"""From collected samples to meta.csv rows: checks, coverage and interpolation.

Every frame gets its pose at its own image stamp. A frame before the first or after the last
sample of a navigation topic is left out (recordings start and stop their topics a little
apart), and the summary says so; a frame inside a silence longer than ``--max-gap`` is a
problem, as is a navigation stamp that goes backwards: a pose is never guessed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skysense.bags.collect import Collected
from skysense.bags.conventions import euler_zyx_deg
from skysense.bags.interp import NS, Series, coverage, interp_linear, interp_slerp, sorted_series
from skysense.bags.plan import WHAT, Plan
from skysense.bags.problems import ProblemLog
from skysense.geometry.geodesy import GeoOrigin, ned_to_geodetic


@dataclass
class Assembled:
    """The clip's rows and what was left out.

    Attributes:
        rows: meta.csv rows of the kept frames (DESIGN.md columns).
        kept: indices into ``Collected.frames`` of those frames.
        origin: the clip's NED origin.
        notes: lines for the summary (frames left out, samples without a value).
    """

    rows: list[dict[str, float]] = field(default_factory=list)
    kept: list[int] = field(default_factory=list)
    origin: GeoOrigin | None = None
    notes: list[str] = field(default_factory=list)


def _clock(ns: int, t0: int) -> str:
    return f"t = {(ns - t0) / NS:.3f} s"


def nav_series(got: Collected, plan: Plan, t0: int, log: ProblemLog) -> dict[str, Series]:
    """Each role's samples as a Series (positions as lat, lon, alt); problems to ``log``."""
    out: dict[str, Series] = {}
    for role, (stamps, values) in got.samples.items():
        spec = plan.roles[role]
        if not stamps:
            log.add(
                f"topic {spec.topic} ({WHAT[role]}): none of its "
                f"{got.no_value.get(role, 0)} messages holds a value (no fix / no estimate)"
            )
            continue
        series, backwards = sorted_series(spec.topic, stamps, values)
        for i, t, latest in backwards:
            log.add(
                f"topic {spec.topic}: message {i} is out of order: its stamp "
                f"({_clock(t, t0)}) is earlier than an earlier message's ({_clock(latest, t0)})",
                f"topic {spec.topic}: stamps out of order",
            )
        if spec.local:
            ned = plan.conventions.to_ned(series.values)
            lat, lon, alt = ned_to_geodetic(ned, plan.origin)
            series = Series(series.topic, series.stamps, np.stack([lat, lon, alt], axis=-1))
        out[role] = series
    return out


def frame_rows(
    got: Collected, plan: Plan, series: dict[str, Series], t0: int, max_gap_ns: int, log: ProblemLog
) -> Assembled:
    """Rows for the frames every series covers; gaps to ``log``, trimmed ends to notes."""
    res = Assembled()
    t = np.array([f.stamp for f in got.frames], np.int64)
    idx = np.array([f.index for f in got.frames])
    keep = np.ones(len(t), bool)
    for role, s in series.items():
        before, after, gaps = coverage(s, t, max_gap_ns)
        for g in gaps:
            log.add(
                f"topic {s.topic} ({WHAT[role]}): no message for "
                f"{(g.end_ns - g.start_ns) / NS:.2f} s, from {_clock(g.start_ns, t0)} to "
                f"{_clock(g.end_ns, t0)}; frames {idx[g.frames[0]]}-{idx[g.frames[-1]]} fall "
                f"in it (--max-gap {max_gap_ns / NS:g} s)"
            )
        for mask, where in ((before, "before the first"), (after, "after the last")):
            if mask.any():
                res.notes.append(f"{int(mask.sum())} frame(s) {where} {s.topic} message left out")
        keep &= ~before & ~after
    if len(t) and not keep.any():
        log.add(
            "no image lies within the navigation data: images from "
            f"{_clock(int(t[0]), t0)} to {_clock(int(t[-1]), t0)}; "
            + "; ".join(
                f"{s.topic} from {_clock(int(s.stamps[0]), t0)} to {_clock(int(s.stamps[-1]), t0)}"
                for s in series.values()
            )
        )
    if log or not keep.any():
        return res
    res.kept = [int(i) for i in np.flatnonzero(keep)]
    res.rows = _rows(plan, series, t[keep], idx[keep], t0)
    first = res.rows[0]
    res.origin = plan.origin or GeoOrigin(first["lat"], first["lon"], first["alt"])
    return res


def _rows(
    plan: Plan, series: dict[str, Series], t: np.ndarray, idx: np.ndarray, t0: int
) -> list[dict[str, float]]:
    pos = series["position"]
    lat = interp_linear(Series(pos.topic, pos.stamps, pos.values[:, :1]), t)[:, 0]
    lon = interp_linear(Series(pos.topic, pos.stamps, pos.values[:, 1:2]), t, period=360.0)[:, 0]
    alt = interp_linear(Series(pos.topic, pos.stamps, pos.values[:, 2:3]), t)[:, 0]
    r_nb = plan.conventions.r_nb(interp_slerp(series["attitude"], t))
    roll, pitch, yaw = euler_zyx_deg(r_nb)
    if "gimbal" in series:
        g = interp_linear(series["gimbal"], t, period=2 * math.pi)
        pan, tilt, groll = (
            np.degrees(a) for a in plan.conventions.gimbal(g[:, 0], g[:, 1], g[:, 2])
        )
    else:
        fixed = plan.fixed_gimbal or (0.0, 0.0, 0.0)
        pan, tilt, groll = (np.full(len(t), float(v)) for v in fixed)
    cols = {
        "lat": lat,
        "lon": lon,
        "alt": alt,
        "roll": roll,
        "pitch": pitch,
        "yaw": yaw,
        "pan": pan,
        "tilt": tilt,
        "gimbal_roll": groll,
    }
    rows = []
    for k in range(len(t)):
        row: dict[str, float] = {"frame": int(idx[k]), "t": (int(t[k]) - t0) / NS}
        row.update({c: float(v[k]) for c, v in cols.items()})
        rows.append(row)
    return rows


def check_frames(got: Collected, plan: Plan, kept: list[int], log: ProblemLog) -> dict[int, bytes]:
    """Frame sizes against the camera, and the masks of the kept frames (frame -> PNG)."""
    cam = got.camera
    if cam is None:
        if plan.camera_info is not None:  # else the plan has said what is wrong
            log.add(f"topic {plan.camera_info} had no usable CameraInfo; give --camera FILE.yaml")
        return {}
    for k in kept:
        f = got.frames[k]
        if f.size != (cam.width, cam.height):
            log.add(
                f"topic {plan.image}: image {f.index} is {f.size[0]}x{f.size[1]}, the camera "
                f"is {cam.width}x{cam.height}",
                f"topic {plan.image}: image size differs",
            )
    masks = {}
    for k in kept:
        f = got.frames[k]
        if f.stamp in got.masks:
            masks[f.index] = got.masks[f.stamp]
    return masks
