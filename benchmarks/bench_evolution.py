"""How fast may the clouds change shape before the estimation under flight conditions fails?

Renders ``paper-approach-flightlike`` (every error of issue 12 on) at one speed with its
``evolution`` set to each level in turn (0: rigid clouds that drift with the wind; 0.3: the
scenario's own), and runs a pipeline config on each with the clip's true masks, the wind never
given, at 50 and 200 m baseline. True masks keep the segmenter out of it: what is left is the
estimation against the clouds' change of shape. It writes one table (markdown and JSON) with
issue 12's bars: the worst 1 km bin from 10 km in, the first inside cell, the outliers over
1 km, the wind error at 8 km (and its root mean square while the nearest cloud is 5-11 km
away, a steadier reading of the same filter), the inside share below 7 km, and where the points
lie along their rays while the nearest cloud is 6-10 km away: the shares in front of their
cloud and behind it, with the median relative error of each (``outside_side.run_sides``; a
point too far mostly stays inside the volume, so the cell scores see the near side only).

In straight flight a cloud surface that slides at ``u`` m/s under a feature moves its bearing
as a range error of ``u / (v sin θ)`` would (``triangulation.cross_speeds``), so the same
evolution costs a 70 kt aircraft 3.5 times the range error of a 250 kt one. ``--weave`` flies
the same clips with the heading swinging in coordinated turns (``sim.trajectory``), the
manoeuvre that tells a slide from a range; ``DEG,S,steady`` has the gimbal hold the camera on
the heading meanwhile (``weave.steady_camera``), where a body-fixed camera swings off the
clouds.

Clips are reused from ``OUT/clips``; each 70 kt clip at 2.5 fps is about 1,050 frames (about
4 minutes on 2 cores). Runs go ``--workers`` at a time with ``--threads`` each. ``--seeds``
renders each level once per scenario seed and adds a table over the seeds: at 70 kt one clip's
worst bin and wind error are one draw (the worst bin moved by 20 points from seed 0 to seed 1).

Examples:
    python benchmarks/bench_evolution.py --out bench-out/evo
    python benchmarks/bench_evolution.py --levels 0,0.3 --speed-kt 250 --out bench-out/evo250
    python benchmarks/bench_evolution.py --configs default,my-flight.yaml --out bench-out/evo
    python benchmarks/bench_evolution.py --out bench-out/evo \
        --variant "flight-drift:triangulation.surface_drift_ms=1.0"
    python benchmarks/bench_evolution.py --levels 0.3 --weave 10,60 --out bench-out/evo-weave
    python benchmarks/bench_evolution.py --levels 0,0.3 --weave 30,120,steady --out bench-out/w
    python benchmarks/bench_evolution.py --levels 0,0.3 --seeds 0,1,2 --out bench-out/evo-seeds
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import yaml

from skysense.core.config import to_plain
from skysense.core.errors import ConfigError
from skysense.formats.run import read_iterations_csv, read_metrics_json
from skysense.inference.config import load_pipeline_config
from skysense.metrics.estimation import FAR, INSIDE, NEAR, wind_error_rms

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_pipeline import FLIGHT_SCENARIO, SKYSENSE, _f, render_scenario
from outside_side import run_sides


def render(
    out: Path, speed_kt: float, level: float, fps: float, workers: int,
    weave: tuple[float, float, bool] | None = None, seed: int = 0,
) -> Path:
    """Render (or reuse) the flight-like clip with ``evolution: level`` (and a ``weave``:
    amplitude in degrees, period in seconds, whether the gimbal holds the camera on the
    heading), drawn with the scenario's ``seed`` (0 is the scenario's own; other seeds draw
    other clouds, gusts and INS errors)."""
    tag = f"_weave{weave[0]:g}x{weave[1]:g}{'s' if weave[2] else ''}" if weave else ""
    tag += f"_seed{seed}" if seed else ""
    scen = yaml.safe_load(FLIGHT_SCENARIO.read_text())
    scen["evolution"] = level
    if seed:
        scen["seed"] = seed
    scen["name"] = f"{scen['name']}-evo{level:g}{tag}"
    if weave:
        scen["weave"] = {"amplitude_deg": weave[0], "period_s": weave[1],
                         "steady_camera": weave[2]}
    clip = out / "clips" / f"clip{speed_kt:.0f}_evo{level:g}{tag}_fps{fps:g}"
    return render_scenario(scen, clip, speed_kt, fps, workers)


def parse_weave(spec: str) -> tuple[float, float, bool]:
    """``DEG,S`` or ``DEG,S,steady`` -> (amplitude, period, steady camera)."""
    parts = spec.split(",")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "steady"):
        raise SystemExit(f"--weave: expected DEG,S or DEG,S,steady, got {spec!r}")
    return float(parts[0]), float(parts[1]), len(parts) == 3


def variant_config(out: Path, spec: str) -> str:
    """Write a variant of default.yaml to ``OUT/configs/NAME.yaml`` and return its path.

    ``spec`` is ``NAME:key=value;key=value`` with dotted keys and YAML values, e.g.
    ``flight-drift:triangulation.surface_drift_ms=1.0;triangulation.max_drift_range_error=0.1``;
    the keys are checked as ``skysense run`` checks a config.
    """
    name, _, sets = spec.partition(":")
    if not name or not sets:
        raise SystemExit(f"--variant {spec!r}: expected NAME:key=value;key=value")
    overrides = {k.strip(): yaml.safe_load(v) for k, _, v in
                 (item.partition("=") for item in sets.split(";"))}
    try:
        cfg = to_plain(load_pipeline_config("default", {**overrides, "name": name}))
    except ConfigError as exc:
        raise SystemExit(f"--variant {spec!r}: {exc}") from None
    path = out / "configs" / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return str(path)


def run_one(clip: Path, config: str, baseline: float, out: Path, threads: int) -> Path:
    """One ``skysense run`` with true masks (reused when its metrics.json is there)."""
    name = Path(config).stem if config.endswith(".yaml") else config
    run = out / "runs" / f"{clip.name}__{name}__{baseline:.0f}m"
    if not (run / "metrics.json").is_file():
        subprocess.run(
            [*SKYSENSE, "run", "--clip", str(clip), "--mask-source", "truth", "--config", config,
             "--baseline-m", str(baseline), "--threads", str(threads), "--no-report",
             "--out", str(run)],
            check=True, stdout=subprocess.DEVNULL,
        )
    return run


def ray_split(clip: Path, run: Path, near_m: float = 6000.0, far_m: float = 10000.0) -> dict:
    """The run's points on the sample frames whose nearest cloud is ``near_m`` to ``far_m``
    away, against the truth boxes along their rays (``outside_side.run_sides``): the shares
    inside, too near and too far, and the median relative error of each side. A point too
    far mostly still falls inside the cloud's volume, one too near never does: the inside
    share of cells sees the near side of a range error only."""
    k, e, d = run_sides(run, clip)
    sel = (near_m <= d) & (d < far_m)
    k, e = k[sel], e[sel]
    if not len(k):
        return {}

    def med(code: int) -> float | None:
        return float(np.median(e[k == code])) if (k == code).any() else None

    return {"points_inside": float(np.mean(k == INSIDE)), "points_near": float(np.mean(k == NEAR)),
            "points_far": float(np.mean(k == FAR)), "near_median": med(NEAR),
            "far_median": med(FAR)}


def result(run: Path, level: float, config: str, baseline: float, seed: int = 0,
           clip: Path | None = None) -> dict:
    m = read_metrics_json(run / "metrics.json")
    return {
        "evolution": level,
        "seed": seed,
        "config": Path(config).stem if config.endswith(".yaml") else config,
        "baseline_m": baseline,
        "worst_bin_lt10km": m.get("inside_share_worst_bin_lt10km"),
        "first_inside_m": m.get("first_inside_m"),
        "outliers_gt1km_of_outside": m.get("outliers_gt1km_share"),
        "outliers_gt1km_of_occupied": m.get("outliers_gt1km_of_occupied"),
        "wind_error_at_8km_ms": m.get("wind_error_at_8km_ms"),
        "wind_rms_5_11km_ms": wind_error_rms(read_iterations_csv(run / "iterations.csv")),
        "inside_lt7km": m.get("inside_share_lt7km"),
        "iteration_ms_p95": m.get("iteration_ms_p95"),
        **(ray_split(clip, run) if clip is not None else {}),
        "run": str(run),
    }


def table(rows: list[dict]) -> str:
    lines = [
        "| evolution | config | baseline | worst 1 km bin < 10 km | first inside km | "
        "outliers > 1 km (of outside; of occupied) | wind error at 8 km | wind rms 5-11 km | "
        "inside < 7 km | points 6-10 km: too near (median short); too far (median long) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    seeded = len({r.get("seed", 0) for r in rows}) > 1
    for r in rows:
        out = (f"{_f(r['outliers_gt1km_of_outside'], pct=True)}; "
               f"{_f(r['outliers_gt1km_of_occupied'], pct=True, digits=2)}")
        level = f"{r['evolution']:g}" + (f" (seed {r['seed']})" if seeded else "")
        lines.append(
            f"| {level} | {r['config']} | {r['baseline_m']:.0f} m | "
            f"{_f(r['worst_bin_lt10km'], pct=True)} | {_f(r['first_inside_m'], 1e-3)} | {out} | "
            f"{_f(r['wind_error_at_8km_ms'], digits=2)} | "
            f"{_f(r['wind_rms_5_11km_ms'], digits=2)} | {_f(r['inside_lt7km'], pct=True)} | "
            f"{_f(r.get('points_near'), pct=True)} ({_f(r.get('near_median'), pct=True)}); "
            f"{_f(r.get('points_far'), pct=True)} ({_f(r.get('far_median'), pct=True)}) |"
        )
    return "\n".join(lines)


def seed_summary(rows: list[dict]) -> str:
    """Each (evolution, config, baseline) over its seeds: the mean and the lowest worst bin,
    the mean first inside cell and the mean wind rms (one clip is one draw of clouds, gusts
    and INS errors; at 70 kt the worst bin moved by 20 points from one seed to the next)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["evolution"], r["config"], r["baseline_m"]), []).append(r)

    def mean(vals: list) -> float | None:
        vals = [v for v in vals if v is not None]
        return sum(vals) / len(vals) if vals else None

    lines = [
        "| evolution | config | baseline | seeds | worst 1 km bin < 10 km, mean (lowest) | "
        "first inside km, mean | wind rms 5-11 km, mean |",
        "|---|---|---|---|---|---|---|",
    ]
    for (lv, c, b), rs in groups.items():
        worst = [r["worst_bin_lt10km"] for r in rs if r["worst_bin_lt10km"] is not None]
        low = min(worst) if worst else None
        lines.append(
            f"| {lv:g} | {c} | {b:.0f} m | {len(rs)} | {_f(mean(worst), pct=True)} "
            f"({_f(low, pct=True)}) | {_f(mean([r['first_inside_m'] for r in rs]), 1e-3)} | "
            f"{_f(mean([r['wind_rms_5_11km_ms'] for r in rs]), digits=2)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--levels", default="0,0.1,0.2,0.3", help="evolution levels, in [0, 1]")
    ap.add_argument("--speed-kt", type=float, default=70.0)
    ap.add_argument("--fps", type=float, default=2.5)
    ap.add_argument("--baselines", default="200,50", help="metres")
    ap.add_argument("--configs", default="default", help="pipeline names or YAML paths")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:K=V;K=V",
                    help="also run default.yaml with these settings (repeatable)")
    ap.add_argument("--weave", default=None, metavar="DEG,S[,steady]",
                    help="fly a weave: heading amplitude (deg) and period (s), and 'steady' for "
                    "a gimbal that holds the camera on the heading; default straight")
    ap.add_argument("--seeds", default="0",
                    help="scenario seeds: each renders its own clips (0: the scenario's own)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    levels = [float(v) for v in args.levels.split(",")]
    baselines = [float(b) for b in args.baselines.split(",")]
    configs = args.configs.split(",") + [variant_config(args.out, v) for v in args.variant]
    weave = parse_weave(args.weave) if args.weave else None
    seeds = [int(v) for v in args.seeds.split(",")]
    clips = {(lv, sd): render(args.out, args.speed_kt, lv, args.fps, args.workers, weave, sd)
             for lv in levels for sd in seeds}
    jobs = [(lv, sd, c, b) for lv in levels for sd in seeds for c in configs for b in baselines]
    with ThreadPoolExecutor(args.workers) as pool:
        futures = {pool.submit(run_one, clips[(lv, sd)], c, b, args.out, args.threads): job
                   for job in jobs for lv, sd, c, b in [job]}
        for i, fut in enumerate(as_completed(futures), 1):
            lv, sd, c, b = futures[fut]
            print(f"[{i}/{len(jobs)}] evolution {lv:g} seed {sd} {c} {b:.0f} m", flush=True)
        runs = {job: fut.result() for fut, job in futures.items()}
    rows = [result(runs[(lv, sd, c, b)], lv, c, b, sd, clips[(lv, sd)])
            for lv, sd, c, b in jobs]
    md = table(rows)
    if len(seeds) > 1:
        md += "\n\nOver the seeds " + ", ".join(map(str, seeds)) + ":\n\n" + seed_summary(rows)
    path = "straight"
    if weave:
        camera = "the camera held on the heading" if weave[2] else "the camera fixed to the body"
        path = f"weaving ±{weave[0]:g}° every {weave[1]:g} s, {camera}"
    note = (f"\n\npaper-approach-flightlike at {args.speed_kt:g} kt, {args.fps:g} fps, {path}, "
            "true masks, the wind not given; worst bin over the 1 km bins of nearest-cloud "
            "distance below 10 km.\n")
    (args.out / "bench_evolution.md").write_text(md + note, encoding="utf-8")
    (args.out / "bench_evolution.json").write_text(json.dumps(rows, indent=2), encoding="utf-8")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
