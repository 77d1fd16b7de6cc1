"""What each figure of a run's report shows and how to read it, one short paragraph each.

Keyed by the plot's file stem (``RUN/plots/STEM.png``); the page puts the paper's figure
number in front. A test checks that every figure the report draws has its caption.
"""

from __future__ import annotations

CAPTIONS: dict[str, tuple[str, str]] = {
    "fig03a_radar": (
        "Figure 3a",
        "The 2D occupancy grid around the aircraft, as a weather radar shows it: nose up, range "
        "rings every 5 km. Blue cells are occupied (darker is more probable); white cells were "
        "seen free, orange ones were hidden or out of view, and a grey background means the "
        "grid keeps no free or occluded cells. Clouds ahead should appear as blue blobs at "
        "their true bearing and range."),
    "fig08_features": (
        "Figure 8",
        "Features per sample frame over time (top: all, detected at this frame, tracked from "
        "earlier frames) and their density, features per segmented cloud pixel (bottom). Few "
        "features mean little to triangulate; a falling density at close range is expected "
        "as clouds fill the view."),
    "fig09_losses": (
        "Figure 9",
        "Features removed per sample frame by each filter stage, and their total. A stage that "
        "dominates the total is where the estimate loses its evidence: contour filter losses "
        "point at the mask, RANSAC and reprojection losses at tracking or poses."),
    "fig10_inside_outside": (
        "Figure 10",
        "Occupied cells inside (solid) and outside (dashed) the ground-truth cloud volumes "
        "against the distance to the nearest cloud centre; without truth, occupied cells over "
        "time. A good estimate grows the solid line as the clouds near while the dashed line "
        "stays low."),
    "fig12_outliers": (
        "Figure 12",
        "Occupied cells outside the truth, split by their distance to the nearest truth volume, "
        "against the distance to the nearest cloud centre. Outliers within 250 m are near "
        "misses at the cells' resolution; those beyond 1 km are false clouds an avoidance unit "
        "would steer around for nothing."),
    "fig11_snapshots3d": (
        "Figure 11",
        "The 3D grid's occupied cells (coloured by probability) at the snapshot distances, with "
        "the truth boxes in red and the aircraft as a black triangle (east, north and height "
        "in km). Cells should fill the red boxes and little else."),
    "figw_wind": (
        "Figure W",
        "skysense's own, not the paper's: the wind removed from the clouds' motion per sample "
        "frame, north and east, and the true drift of the nearest cloud where the clip has it "
        "(dashed). In straight flight the along-track "
        "part cannot be seen and is held near the prior (calm air unless a wind is given); "
        "the cross-track part should settle "
        "within about 1 m/s of the dashed line before the clouds are 8 km away."),
}


def caption(stem: str) -> str:
    """The figure's caption: its number and what it shows (the stem, if it has none)."""
    number, text = CAPTIONS.get(stem, ("", ""))
    return f"{number}. {text}" if text else stem
