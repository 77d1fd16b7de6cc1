"""Rendering speed of the paper-approach scenario at 800x600 (target: >= 5 frames/s on 2 cores).

Prints frames per second for (1) the renderer alone in one process, over frames spread along
the whole approach (far, mid and close clouds), and (2) the full clip writer (render + PNG
frames and masks) with all cores. Not a test: timings depend on what else the machine runs.

    .venv/bin/python benchmarks/bench_render.py [--frames 40] [--workers 2] [--size 800x600]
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--size", default="800x600")
    ap.add_argument("--speed-kt", type=float, default=70.0)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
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
