"""Where a run's points outside the cloud volumes lie: in front of a volume, behind it, beside.

Each triangulated point of a run (``samples.npz``) that lies in no truth box is cast back
along its ray from the camera: if the ray crosses a box, the point is *in front* of it
(nearer than where the ray enters, the conservative side for avoidance) or *behind* it;
a ray that crosses no box is *beside* every cloud (a bearing or wind error). The relative
range error is how far in front (or behind the last exit), as a share of the range. Read per
1 km bin of the distance to the nearest cloud, as ``inside_share_by_km``. A point behind a
volume's front face is inside it until it passes the back, so the cell scores see mostly the
front side of a range error (``bench_evolution.py`` reads both sides over 6-10 km).

Not a test: a diagnostic of the estimation's errors on a clip with truth.

    .venv/bin/python benchmarks/outside_side.py RUN CLIP [--bins 6,7,8,9]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from skysense.formats import read_clip
from skysense.formats.run import read_iterations_csv
from skysense.formats.samples import read_samples_npz
from skysense.metrics.estimation import BESIDE, FAR, INSIDE, NEAR, points_along_rays
from skysense.metrics.truth import clip_truth_motion

SIDES = {INSIDE: "inside", NEAR: "front", FAR: "behind", BESIDE: "beside"}


def run_sides(run: Path, clip: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every point of ``run`` against the clip's truth boxes moved to its sample frame's time
    (``metrics.estimation.points_along_rays``): (N,) codes, (N,) relative range errors and
    (N,) the distance (m) from the aircraft to the nearest cloud on the point's frame."""
    c = read_clip(clip)
    motion = clip_truth_motion(c)
    lo0 = np.stack([t.lo for t in c.truth])
    hi0 = np.stack([t.hi for t in c.truth])
    samples = read_samples_npz(run / "samples.npz").samples
    dist = {int(r["frame"]): r.get("dist_nearest_cloud_m", np.nan)
            for r in read_iterations_csv(run / "iterations.csv")}
    codes, errs, dists = [np.zeros(0, np.int64)], [np.zeros(0)], [np.zeros(0)]
    for s in samples:
        if not len(s.points):
            continue
        off, _ = motion.at(float(s.t))
        k, e = points_along_rays(s.points, s.camera_ned, lo0 + off, hi0 + off)
        codes.append(k)
        errs.append(e)
        dists.append(np.full(len(k), dist.get(int(s.frame), np.nan)))
    return np.concatenate(codes), np.concatenate(errs), np.concatenate(dists)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("clip", type=Path)
    ap.add_argument("--bins", default="4,5,6,7,8,9", help="1 km bins of nearest-cloud distance")
    args = ap.parse_args()
    sides, errs, dists = run_sides(args.run, args.clip)
    print("| km | points | inside | in front | behind | beside | median range error in front "
          "| behind |")
    print("|---|---|---|---|---|---|---|---|")
    for km in (int(k) for k in args.bins.split(",")):
        sel = (km * 1000.0 <= dists) & (dists < (km + 1) * 1000.0)
        side, err = sides[sel], errs[sel]
        if not len(side):
            continue
        share = {name: 100 * float((side == k).mean()) for k, name in SIDES.items()}
        med = {k: f"{100 * np.median(err[side == k]):.1f} %" if (side == k).any() else "-"
               for k in (NEAR, FAR)}
        print(f"| {km} | {len(side)} | {share['inside']:.1f} % | {share['front']:.1f} % | "
              f"{share['behind']:.1f} % | {share['beside']:.1f} % | {med[NEAR]} | {med[FAR]} |")


if __name__ == "__main__":
    main()
