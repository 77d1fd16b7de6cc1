"""Where a run's points outside the cloud volumes lie: in front of a volume, behind it, beside.

Each triangulated point of a run (``samples.npz``) that lies in no truth box is cast back
along its ray from the camera: if the ray crosses a box, the point is *in front* of it
(nearer than where the ray enters, the conservative side for avoidance) or *behind* it;
a ray that crosses no box is *beside* every cloud (a bearing or wind error). The relative
range error is how far in front, as a share of the range. Read per 1 km bin of the
distance to the nearest cloud, as ``inside_share_by_km``.

Not a test: a diagnostic of the estimation's errors on a clip with truth.

    .venv/bin/python benchmarks/outside_side.py RUN CLIP [--bins 6,7,8,9]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from skysense.formats import read_clip
from skysense.formats.samples import read_samples_npz
from skysense.metrics.truth import clip_truth_motion

SIDES = ("inside", "front", "behind", "beside")


def ray_box_sides(
    points: np.ndarray, camera: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each point's side of the truth boxes and its relative range error.

    Args:
        points: (N, 3) NED points; camera: (3,) the camera centre; lo, hi: (K, 3) boxes.

    Returns:
        side (N,) of 'inside', 'front', 'behind', 'beside'; error (N,) for the points in
        front, the share of the range by which they fall short of the nearest entry (NaN
        for the others).
    """
    v = points - camera
    r = np.linalg.norm(v, axis=1)
    u = v / np.maximum(r, 1e-9)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):  # slab test, rays parallel to a face
        t1 = (lo[None] - camera) / u[:, None]
        t2 = (hi[None] - camera) / u[:, None]
    enter = np.nanmax(np.minimum(t1, t2), axis=2)
    leave = np.nanmin(np.maximum(t1, t2), axis=2)
    hit = leave >= np.maximum(enter, 0.0)
    inside = np.all((points[:, None] >= lo[None]) & (points[:, None] <= hi[None]), axis=2).any(1)
    side = np.full(len(points), "beside", dtype=object)
    err = np.full(len(points), np.nan)
    first = np.where(hit, enter, np.inf).min(axis=1)
    front = ~inside & hit.any(1) & (r < first)
    behind = ~inside & hit.any(1) & ~front
    side[inside], side[front], side[behind] = "inside", "front", "behind"
    err[front] = (first[front] - r[front]) / first[front]
    return side, err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("clip", type=Path)
    ap.add_argument("--bins", default="4,5,6,7,8,9", help="1 km bins of nearest-cloud distance")
    args = ap.parse_args()
    clip = read_clip(args.clip)
    motion = clip_truth_motion(clip)
    lo0 = np.stack([c.lo for c in clip.truth])
    hi0 = np.stack([c.hi for c in clip.truth])
    samples = read_samples_npz(args.run / "samples.npz").samples
    with (args.run / "iterations.csv").open(newline="", encoding="utf-8") as f:
        dist = {int(r["frame"]): float(r["dist_nearest_cloud_m"]) for r in csv.DictReader(f)}
    print("| km | points | inside | in front | behind | beside | median range error in front |")
    print("|---|---|---|---|---|---|---|")
    for km in (int(k) for k in args.bins.split(",")):
        sides, errs = [], []
        for s in samples:
            d = dist.get(int(s.frame), np.nan)
            if not (km * 1000 <= d < (km + 1) * 1000) or not len(s.points):
                continue
            off, _ = motion.at(float(s.t))
            side, err = ray_box_sides(s.points, s.camera_ned, lo0 + off, hi0 + off)
            sides.append(side)
            errs.append(err[side == "front"])
        if not sides:
            continue
        side = np.concatenate(sides)
        share = {k: 100 * float((side == k).mean()) for k in SIDES}
        front = np.concatenate(errs)
        med = f"{100 * np.median(front):.1f} %" if len(front) else "-"
        print(f"| {km} | {len(side)} | {share['inside']:.1f} % | {share['front']:.1f} % | "
              f"{share['behind']:.1f} % | {share['beside']:.1f} % | {med} |")


if __name__ == "__main__":
    main()
