"""Sliding-window bundle adjustment: scipy (the runtime's) against GTSAM, accuracy and time.

Synthetic windows, no rendering: the ``Camera.from_fov(800, 600, 60, 45)`` camera on an
aircraft flying north at 128 m/s, W sample frames 50 or 200 m apart, 10 tracks (starting at
views spread over the window, each running to its last view) of 100 cloud points 6–12 km
ahead, ±3 km to the side and 0–2 km above, ``--noise-px`` of pixel noise. The INS poses carry
an attitude bias (0.1° per axis, common to the window), a random walk (0.02° per frame) and
white noise (0.05°), and a position bias (1 m) with white noise (0.5 m). Both solvers get the
same 40 points per track (those ``adjust_window`` drew), the same starting points (DLT at the
INS poses), priors of 0.1° and 1 m, pixels weighted by ``--noise-px`` and a Huber loss at
1 px; GTSAM's LM stops at the same relative cost decrease (1e-3) and 20 iterations.

Columns: relative attitude error (RMS over the views after removing the window's mean error
rotation, which no image can see) before and after; median |range error| of *all* points
re-triangulated (DLT + Gauss–Newton) with the refined poses, before and after; time per
window, median and p95 over ``--seeds`` windows (GTSAM's includes building the graph from the
arrays, one Python call per factor, as the pipeline would have to). Timed on one thread
(threadpoolctl) of a shared 2-core machine.

Measured 2026-12-16 (``--seeds 20``, the other core busy with another job, so p95s inflated):

| solver | W | baseline m | rel. att. deg before / after | range err m before / after | ms | p95 |
|---|---|---|---|---|---|---|
| scipy | 5 | 50 | 0.079 / 0.0077 | 2587 / 727 | 38.9 | 54.3 |
| gtsam | 5 | 50 | 0.079 / 0.0121 | 2587 / 768 | 110.4 | 180.7 |
| scipy | 5 | 200 | 0.079 / 0.0077 | 710 / 198 | 36.2 | 60.4 |
| gtsam | 5 | 200 | 0.079 / 0.0079 | 710 / 195 | 64.3 | 130.4 |
| scipy | 10 | 50 | 0.090 / 0.0081 | 1431 / 359 | 48.1 | 70.3 |
| gtsam | 10 | 50 | 0.090 / 0.0104 | 1431 / 359 | 148.4 | 313.8 |
| scipy | 10 | 200 | 0.090 / 0.0107 | 394 / 102 | 60.7 | 87.9 |
| gtsam | 10 | 200 | 0.090 / 0.0100 | 394 / 103 | 89.9 | 215.8 |

Of GTSAM's time, building the graph is ~12 ms; LM takes 13 iterations at 50 m, 7 at 200 m
(17 and 11 at its default relative tolerance 1e-5, no more accurate); scipy's trf takes 4–6.

Example:
    .venv/bin/python benchmarks/bench_adjustment.py --seeds 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.adjustment import adjust_window
from skysense.inference.triangulation import refine_points, triangulate_dlt

K = Camera.from_fov(800, 600, 60, 45).K
SIGMA_DEG, SIGMA_M, LOSS_PX = 0.1, 1.0, 1.0


def scene(rng: np.random.Generator, w: int, baseline: float, noise_px: float) -> dict:
    """One window: true and INS poses, times, tracks and their true points."""
    times = np.arange(w) * baseline / 128.0
    C = np.stack([[128.0 * t, 0.0, -1000.0] for t in times])
    R = np.stack([Pose.from_attitude(c, 0, 0, 0).R_nc for c in C])
    tracks, truth = [], []
    for start in np.linspace(0, w - 2, 10).astype(int):
        vi = np.arange(start, w)
        X = C[-1] + np.stack(
            [rng.uniform(6e3, 12e3, 100), rng.uniform(-3e3, 3e3, 100), rng.uniform(-2e3, 0, 100)],
            axis=1,
        )
        xc = np.einsum("vji,vnj->vni", R[vi], X[None] - C[vi, None])
        uv = (xc @ K.T)[..., :2] / xc[..., 2:]
        ok = np.all((xc[..., 2] > 0) & (uv > 5).all(2) & (uv < [795, 595]).all(2), axis=0)
        tracks.append((vi, uv[:, ok] + rng.normal(0, noise_px, uv[:, ok].shape)))
        truth.append(X[ok])
    walk = np.cumsum(rng.normal(0, np.radians(0.02), (w, 3)), axis=0)
    att = rng.normal(0, np.radians(0.1), 3) + walk + rng.normal(0, np.radians(0.05), (w, 3))
    R_ins = Rotation.from_rotvec(att).as_matrix() @ R
    C_ins = C + rng.normal(0, 1.0, 3) + rng.normal(0, 0.5, C.shape)
    return dict(times=times, R=R, C=C, R_ins=R_ins, C_ins=C_ins, tracks=tracks, truth=truth)


def rel_deg(R_est: np.ndarray, R_true: np.ndarray) -> float:
    """RMS attitude error (deg) after removing the window's mean error rotation."""
    E = Rotation.from_matrix(R_est @ R_true.transpose(0, 2, 1))
    return float(np.degrees(np.sqrt(np.mean((E * E.mean().inv()).magnitude() ** 2))))


def range_error(R: np.ndarray, C: np.ndarray, sc: dict) -> float:
    """Median |range error| (m) of every point re-triangulated with poses (R, C)."""
    errs = []
    for (vi, obs), X in zip(sc["tracks"], sc["truth"], strict=True):
        c0 = C[vi].mean(axis=0)
        t = -np.einsum("vji,vj->vi", R[vi], C[vi] - c0)
        P = K[None] @ np.concatenate([R[vi].transpose(0, 2, 1), t[:, :, None]], axis=2)
        Xe = refine_points(P, obs, triangulate_dlt(P, obs)) + c0
        ref = sc["C"][-1]
        errs.append(np.linalg.norm(Xe - ref, axis=1) - np.linalg.norm(X - ref, axis=1))
    return float(np.median(np.abs(np.concatenate(errs))))


def run_scipy(sc: dict, noise_px: float) -> tuple[np.ndarray, np.ndarray, float, list]:
    res = adjust_window(
        sc["R_ins"], sc["C_ins"], sc["times"], sc["tracks"], K,
        position_sigma_m=SIGMA_M, attitude_sigma_deg=SIGMA_DEG, loss_px=LOSS_PX,
        pixel_sigma_px=noise_px,
    )  # fmt: skip
    chosen = [np.flatnonzero(np.isfinite(p[:, 0])) for p in res.points]
    return res.R_nc, res.C, res.ms, chosen


def run_gtsam(sc: dict, noise_px: float, chosen: list) -> tuple[np.ndarray, np.ndarray, float]:
    """GTSAM 4.3: projection factors with a Huber noise model, Pose3 priors, LM."""
    import gtsam
    from gtsam.symbol_shorthand import L, X

    t0 = time.perf_counter()
    origin = sc["C_ins"].mean(axis=0)
    c_loc = sc["C_ins"] - origin
    cal = gtsam.Cal3_S2(K[0, 0], K[1, 1], 0.0, K[0, 2], K[1, 2])
    pix = gtsam.noiseModel.Robust.Create(
        gtsam.noiseModel.mEstimator.Huber.Create(LOSS_PX / noise_px),
        gtsam.noiseModel.Isotropic.Sigma(2, noise_px),
    )
    prior = gtsam.noiseModel.Diagonal.Sigmas(np.r_[[np.radians(SIGMA_DEG)] * 3, [SIGMA_M] * 3])
    graph, init = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k, (Rk, ck) in enumerate(zip(sc["R_ins"], c_loc, strict=True)):
        pose = gtsam.Pose3(gtsam.Rot3(Rk), ck)
        graph.add(gtsam.PriorFactorPose3(X(k), pose, prior))
        init.insert(X(k), pose)
    j = 0
    for (vi, obs), idx in zip(sc["tracks"], chosen, strict=True):
        R, c = sc["R_ins"][vi], c_loc[vi]
        P = K[None] @ np.concatenate(
            [R.transpose(0, 2, 1), -np.einsum("vji,vj->vi", R, c)[:, :, None]], axis=2
        )
        pts = refine_points(P, obs[:, idx], triangulate_dlt(P, obs[:, idx]), iterations=3)
        for n, p in zip(idx, pts, strict=True):
            init.insert(L(j), p)
            for v, k in enumerate(vi):
                graph.add(
                    gtsam.GenericProjectionFactorCal3_S2(obs[v, n], pix, X(int(k)), L(j), cal)
                )
            j += 1
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(20)
    params.setRelativeErrorTol(1e-3)
    out = gtsam.LevenbergMarquardtOptimizer(graph, init, params).optimize()
    poses = [out.atPose3(X(k)) for k in range(len(c_loc))]
    R_out = np.stack([p.rotation().matrix() for p in poses])
    C_out = np.stack([p.translation() for p in poses]) + origin
    return R_out, C_out, (time.perf_counter() - t0) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20, help="windows per row")
    ap.add_argument("--noise-px", type=float, default=0.2, help="pixel noise (1 sigma)")
    ap.add_argument("--no-gtsam", action="store_true", help="scipy only")
    args = ap.parse_args()
    threadpool_limits(1)
    try:
        import gtsam  # noqa: F401

        solvers = ["scipy"] if args.no_gtsam else ["scipy", "gtsam"]
    except ImportError:
        print("gtsam not importable (pip install gtsam==4.3.0): scipy only")
        solvers = ["scipy"]
    print("| solver | W | baseline m | rel. att. deg before / after | "
          "range err m before / after | ms | p95 |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for w in (5, 10):
        for baseline in (50.0, 200.0):
            rows: dict[str, list] = {s: [] for s in solvers}
            for seed in range(args.seeds):
                sc = scene(np.random.default_rng(seed), w, baseline, args.noise_px)
                before = (rel_deg(sc["R_ins"], sc["R"]), range_error(sc["R_ins"], sc["C_ins"], sc))
                R, C, ms, chosen = run_scipy(sc, args.noise_px)
                rows["scipy"].append((*before, rel_deg(R, sc["R"]), range_error(R, C, sc), ms))
                if "gtsam" in rows:
                    R, C, ms = run_gtsam(sc, args.noise_px, chosen)
                    rows["gtsam"].append((*before, rel_deg(R, sc["R"]), range_error(R, C, sc), ms))
            for s, r in rows.items():
                a = np.asarray(r)
                print(
                    f"| {s} | {w} | {baseline:.0f} | {np.mean(a[:, 0]):.3f} / "
                    f"{np.mean(a[:, 2]):.4f} | {np.median(a[:, 1]):.0f} / {np.median(a[:, 3]):.0f}"
                    f" | {np.median(a[:, 4]):.1f} | {np.percentile(a[:, 4], 95):.1f} |"
                )


if __name__ == "__main__":
    main()
