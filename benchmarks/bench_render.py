"""Rendering speed of the paper-approach scenario at 800x600 (target: >= 5 frames/s on 2 cores).

Prints frames per second for (1) the renderer alone in one process, over frames spread along
the whole approach (far, mid and close clouds), and (2) the full clip writer (render + PNG
frames and masks) with all cores. Not a test: timings depend on what else the machine runs.

    .venv/bin/python benchmarks/bench_render.py [--frames 40] [--workers 2] [--size 800x600]
    .venv/bin/python benchmarks/bench_render.py --stills 30 [--size 800x600]

``--stills N`` times instead ``sample_still`` for every cloud style, N images each in one
process (CPU time), beside the original look (``cumulus``): each style should cost at most 3x.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from skysense.sim import load_scenario, render, render_clip, scenario_frame_times, scenario_world
from skysense.sim.clip import any_cloud_in_view
from skysense.sim.parallel import default_workers, limit_blas_threads


def stills(n: int, size: tuple[int, int]) -> None:
    """CPU ms per still image for each cloud style, and its ratio to the original look's."""
    from skysense.sim import sample_still
    from skysense.sim.styles import CLOUD_STYLES, Recipe

    limit_blas_threads()
    base = None
    for style in ("cumulus", *[c for c in CLOUD_STYLES if c != "cumulus"]):
        sample_still(99, 0, size, recipe=Recipe(style))  # warm-up (ray grid cache)
        c0 = time.process_time()
        for i in range(n):
            sample_still(7, i, size, recipe=Recipe(style))
        ms = 1000 * (time.process_time() - c0) / n
        base = ms if base is None else base
        print(f"{style:<14} {ms:7.0f} ms/image CPU ({size[0]}x{size[1]})  x{ms / base:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--size", default="800x600")
    ap.add_argument("--speed-kt", type=float, default=70.0)
    ap.add_argument("--stills", type=int, default=0, help="time N stills of every cloud style")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    if args.stills:
        stills(args.stills, (w, h))
        return
    s = load_scenario("paper-approach", speed_kt=args.speed_kt, size=[w, h])
    world = scenario_world(s)
    cam = s.camera()
    all_t = scenario_frame_times(s, lambda t: any_cloud_in_view(world, s, t))
    print(f"paper-approach at {args.speed_kt:g} kt: {len(all_t)} frames, {all_t[-1]:.1f} s")
    ts = np.linspace(0.0, all_t[-1], args.frames)
    limit_blas_threads()  # as the clip and dataset workers do
    render(world, cam, s.pose(0.0), 0.0)  # warm-up (ray grid cache)
    t0, c0 = time.perf_counter(), time.process_time()
    cloud = []
    for t in ts:
        cloud.append(render(world, cam, s.pose(t), t).mask.mean())
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"renderer, 1 process: {args.frames / dt:.2f} frames/s "
        f"({1000 * dt / args.frames:.0f} ms/frame, "
        f"{w}x{h}, mean cloud cover {np.mean(cloud):.1%})"
    )
    print(
        f"renderer, CPU time: {args.frames / cpu:.2f} frames per CPU-second "
        f"(one free core; x{args.workers} cores = {args.workers * args.frames / cpu:.1f} frames/s)"
    )
    n = args.frames
    stride = max(1, len(all_t) // n)
    s_clip = load_scenario(
        "paper-approach", speed_kt=args.speed_kt * stride, size=[w, h], max_frames=n
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        render_clip(s_clip, Path(tmp) / "clip", workers=args.workers)
        dt = time.perf_counter() - t0
    print(
        f"clip writer, {args.workers} processes: {n / dt:.2f} frames/s "
        "incl. PNG writing and start-up "
        f"({n} frames spread over the approach; load average {os.getloadavg()[0]:.1f})"
    )


if __name__ == "__main__":
    main()
