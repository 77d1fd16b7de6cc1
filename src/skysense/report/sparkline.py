"""A run's inside share against range as a small inline SVG, for the campaign page.

One line per run on shared axes, so runs can be compared row by row: the distance to the
nearest cloud runs from the farthest of the campaign (left) to the nearest (right), as the
aircraft approaches; dashed lines mark 11 and 7 km (the metrics' ranges) and 90 % (reliable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

WIDTH, HEIGHT, PAD = 168, 40, 2


def inside_series(rows: Sequence[dict[str, float]]) -> list[tuple[float, float]]:
    """(distance m, inside share) per sample frame with occupied cells, in time order."""
    out = []
    for r in rows:
        occ, ins, d = r.get("occupied_cells"), r.get("inside_cells"), r.get("dist_nearest_cloud_m")
        if occ is None or ins is None or d is None:
            continue
        if math.isfinite(occ) and occ > 0 and math.isfinite(ins) and math.isfinite(d):
            out.append((float(d), float(ins) / float(occ)))
    return out


def sparkline_svg(series: Sequence[tuple[float, float]], far_m: float, near_m: float = 0.0) -> str:
    """The SVG of ``series`` on a ``far_m``..``near_m`` (left to right) by 0..1 frame."""
    span = max(far_m - near_m, 1.0)

    def x(d: float) -> float:
        return PAD + (WIDTH - 2 * PAD) * (1.0 - min(max(d - near_m, 0.0), span) / span)

    def y(s: float) -> float:
        return PAD + (HEIGHT - 2 * PAD) * (1.0 - min(max(s, 0.0), 1.0))

    marks = "".join(
        f"<line x1='{x(d):.1f}' y1='{PAD}' x2='{x(d):.1f}' y2='{HEIGHT - PAD}' class='km'/>"
        for d in (11000.0, 7000.0)
        if near_m < d < far_m
    )
    marks += f"<line x1='{PAD}' y1='{y(0.9):.1f}' x2='{WIDTH - PAD}' y2='{y(0.9):.1f}' class='km'/>"
    if series:
        pts = " ".join(f"{x(d):.1f},{y(s):.1f}" for d, s in series)
        body = f"<polyline points='{pts}' class='share'/>"
        last_d, last_s = series[-1]
        body += f"<circle cx='{x(last_d):.1f}' cy='{y(last_s):.1f}' r='1.8' class='end'/>"
        tip = (f"{len(series)} sample frames with occupied cells, "
               f"{series[0][0] / 1000:.1f} to {series[-1][0] / 1000:.1f} km")
    else:
        body = (f"<text x='{WIDTH / 2:.0f}' y='{HEIGHT / 2 + 4:.0f}' class='none'>"
                "no occupied cells</text>")
        tip = "no sample frame with occupied cells"
    return (f"<svg class='spark' width='{WIDTH}' height='{HEIGHT}' viewBox='0 0 {WIDTH} {HEIGHT}'"
            f" role='img'><title>{tip}</title><rect x='0.5' y='0.5' width='{WIDTH - 1}'"
            f" height='{HEIGHT - 1}' class='frame'/>{marks}{body}</svg>")
