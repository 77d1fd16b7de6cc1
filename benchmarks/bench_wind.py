"""Benchmark measure_wind (issue 12 part 2): accuracy and time on synthetic straight flights.

Scenes as in tests/inference/test_wind_estimate.py: camera 800×600 px, 60°×45°, flying north at
128 m/s, looking ahead, points 8–12 km ahead, 10 views per track every 0.39 s (50 m) or 1.56 s
(200 m), Gaussian pixel noise. In straight flight only the wind across the track is observable
(see the module docstring), so the error is reported for that component; the along-track part
stays at the prior. Time is measured with the calling thread only (set OMP/OPENBLAS threads to 1
for one-core figures).

Example:
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_wind.py --repeats 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.wind_estimate import measure_wind

K = Camera.from_fov(800, 600, 60, 45).K
SPEED = 128.0


def scene(
    wind: np.ndarray,
    rng: np.random.Generator,
    n_tracks: int,
    dt: float,
    noise: float,
    n_points: int = 200,
    n_views: int = 10,
) -> list:
    """Straight flight north; tracks ``(obs, R_cn, C, times)`` ending at t = 100 s."""
    tau = dt * np.arange(n_views)[::-1]
    C = np.stack([-SPEED * tau, 0 * tau, -3000 + 0 * tau], 1)
    R = np.stack([Pose.from_attitude(c, 0, 0, 0).R_cn for c in C])
    tracks = []
    for _ in range(n_tracks):
        X = np.stack(
            [
                rng.uniform(8000, 12000, n_points),
                rng.uniform(-3000, 3000, n_points),
                -3000 + rng.uniform(-600, 600, n_points),
            ],
            1,
        )
        xc = np.einsum("vij,vnj->vni", R, X[None] - wind * tau[:, None, None] - C[:, None])
        uv = (xc @ K.T)[..., :2] / xc[..., 2:3] + rng.normal(0, noise, (n_views, n_points, 2))
        tracks.append((uv, R, C, 100.0 - tau))
    return tracks


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=10, help="scenes per configuration")
    p.add_argument("--iterations", type=int, default=3, help="measure_wind iterations")
    args = p.parse_args()
    wind = np.array([2.0, -4.0, 0.0])
    n = np.array([SPEED, 0, 0]) - wind
    n /= np.linalg.norm(n)
    across = np.array([-n[1], n[0], 0.0])
    print(
        "| baseline | tracks | noise px | across err median / max (m/s) | reported σ across "
        "| time median / p95 (ms) |"
    )
    print("|---|---|---|---|---|---|")
    for dt, base in ((0.39, 50), (1.56, 200)):
        for n_tracks in (5, 10):
            for noise in (0.1, 0.3):
                rng = np.random.default_rng(0)
                errs, sig, times = [], [], []
                for _ in range(args.repeats):
                    tracks = scene(wind, rng, n_tracks, dt, noise)
                    t0 = time.perf_counter()
                    m = measure_wind(tracks, K, 100.0, iterations=args.iterations)
                    times.append((time.perf_counter() - t0) * 1e3)
                    if m is None:
                        errs.append(np.inf)
                        continue
                    errs.append(abs((m.wind_ned - wind) @ across))
                    sig.append(float(np.sqrt(across @ m.cov @ across)))
                print(
                    f"| {base} m | {n_tracks} | {noise} | {np.median(errs):.3f} / "
                    f"{np.max(errs):.3f} | {np.median(sig):.3f} | {np.median(times):.1f} / "
                    f"{np.percentile(times, 95):.1f} |"
                )


if __name__ == "__main__":
    main()
