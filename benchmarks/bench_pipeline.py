"""Benchmark the cloud position estimation on the paper's approach (its section 3.2.1).

Renders ``paper-approach`` clips with ``skysense sim clip`` (70 and 250 kt; once clean and once
with the flight-test troubles the paper reports: INS noise of 1 m and 0.05° and a 50 ms offset
between image and metadata), and runs ``paper.yaml`` and ``default.yaml`` at 50 and 200 m
baseline on each, with the clip's masks (``truth``) and, given ``--model``, with a segmenter.
The runs are one ``skysense campaign`` (written to ``OUT/bench_pipeline_campaign.yaml``, run
into ``OUT/campaign``; a run finished earlier with the same inputs is reused), so they run
``--workers`` at a time on a local Dask cluster, or on a cluster with ``--scheduler``; each
run's peak memory is still its own (it is reset at the start of every run). It writes one table
(markdown and JSON): inside share closer than 7 km and farther than 11 km, first inside
distance, share of outliers over 1 km, median / p95 iteration time at the clip's size, the time
between sample frames, peak memory and its growth over the run; and checks the bars of issue 6
(real time everywhere; default.yaml at 200 m: >= 90 % inside below 7 km and the first inside
cell beyond 10 km).

``--ablate`` also runs default.yaml with each improvement flipped in turn (truth masks, at
``--ablate-baselines``), which is how the switches in default.yaml were chosen; the mask hold
(``filters.mask_hold_frames``) acts only on a segmenter's masks, so with ``--model`` its
ablation also runs with the model.

The full run renders about 10,700 frames (70 kt: ~4,200 per clip; 250 kt: ~1,200; each clean
and noisy) at 10 fps, hours on a 2-core machine; clips are reused from ``OUT/clips``.

Runs in parallel share the machine: the iteration times are those of one run while the other
workers run theirs, each with ``--threads`` (1) onnxruntime/OpenCV threads. ``--workers 1
--threads 2`` times each run alone on both cores, as the sequential loop before it did.

Examples:
    python benchmarks/bench_pipeline.py --quick --out bench-out/pipeline
    python benchmarks/bench_pipeline.py --model model.onnx --ablate --out bench-out/pipeline
    python benchmarks/bench_pipeline.py --quick --scheduler tcp://head:8786 --out /shared/pipe
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import yaml

from skysense.campaign import load_campaign, run_campaign

ROOT = Path(__file__).resolve().parents[1]
SKYSENSE = [sys.executable, "-m", "skysense.cli"]
SCENARIO = ROOT / "configs" / "scenarios" / "paper-approach.yaml"
FLIGHT_SCENARIO = ROOT / "configs" / "scenarios" / "paper-approach-flightlike.yaml"
#: clip kinds: clean paper-approach, with the white INS noise of issue 6, and flight-like
#: (paper-approach-flightlike: every error of issue 12 on, the wind not given to the runs)
CLIP_KINDS = ("clean", "noisy", "flight")

#: improvement name -> (the setting that turns it on, the paper's setting)
IMPROVEMENTS = {
    "absolute_poses": ("triangulation.absolute_poses", True, False),
    "min_angle": ("triangulation.min_angle_deg", 0.3, 0.0),
    "merge_duplicates": ("filters.merge_duplicates_px", 2.0, 0.0),
    "decay_visible_only": ("grid.decay_visible_only", True, False),
    "free_occluded_2d": ("grid.free_occluded_2d", True, False),
    "mask_hold": ("filters.mask_hold_frames", 2, 0),
    "mask_dilate": ("filters.mask_dilate_px", 6, 0),
}
#: improvements that act only on a segmenter's masks: with --model their ablation runs with
#: the model too (with the clip's true masks they must merely cost nothing).
MODEL_ABLATIONS = {"mask_hold", "mask_dilate"}
#: the flight-condition parts of issue 12, flipped one at a time in default.yaml (the flight
#: preset until issue 24 made it the default) on the flight-like clips: name -> (setting, on, off)
FLIGHT_PARTS = {
    "wind_estimate": ("wind.estimate.enabled", True, False),
    "adjustment": ("adjustment.enabled", True, False),
    "time_offset": ("adjustment.estimate_time_offset", True, False),
    "range_median": ("triangulation.range_median_px", 40.0, 0.0),
    "mask_dilate": ("filters.mask_dilate_px", 6, 0),
    "terrain": ("plausibility.min_height_above_terrain_m", 150.0, None),
}


def flight_ablations() -> list[tuple[str, str, dict]]:
    """default.yaml with each flight-condition part flipped (name, label, overrides)."""
    base = yaml.safe_load((ROOT / "configs" / "pipeline" / "default.yaml").read_text())
    out = []
    for name, (dotted, on, off) in FLIGHT_PARTS.items():
        node = base
        for k in dotted.split(".")[:-1]:
            node = node.get(k, {})
        is_on = node.get(dotted.split(".")[-1], off) != off
        label = f"default {'−' if is_on else '+'} {name}"
        out.append((name, label, {dotted: off if is_on else on}))
    return out


def ablations() -> list[tuple[str, str, dict]]:
    """default.yaml with each improvement flipped: off where default.yaml has it on, and on
    where default.yaml left it off (so both decisions are measured). (name, label, overrides)."""
    base = yaml.safe_load((ROOT / "configs" / "pipeline" / "default.yaml").read_text())
    out = []
    for name, (dotted, on, off) in IMPROVEMENTS.items():
        sect, key = dotted.split(".")
        is_on = base[sect][key] != off
        label = f"default {'−' if is_on else '+'} {name}"
        out.append((name, label, {dotted: off if is_on else on}))
    return out


def render_scenario(
    scen: dict, clip: Path, speed_kt: float, fps: float, workers: int,
    max_frames: int | None = None,
) -> Path:
    """Render (or reuse) a clip of the scenario mapping ``scen`` into ``clip`` with ``skysense
    sim clip``; the scenario is written beside it as ``CLIP.yaml``."""
    if (clip / "meta.csv").is_file():
        return clip
    scen_path = clip.parent / f"{clip.name}.yaml"  # not with_suffix: "fps2.5" has a dot
    scen_path.parent.mkdir(parents=True, exist_ok=True)
    scen_path.write_text(yaml.safe_dump(scen, sort_keys=False))
    cmd = [*SKYSENSE, "sim", "clip", "--scenario", str(scen_path), "--speed-kt", str(speed_kt),
           "--fps", str(fps), "--workers", str(workers), "--out", str(clip)]
    if max_frames:
        cmd += ["--max-frames", str(max_frames)]
    print("render", clip.name, flush=True)
    subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
    return clip


def render(
    out: Path, speed_kt: float, kind: str, fps: float, max_frames: int | None, workers: int
) -> Path:
    """Render (or reuse) one paper-approach clip of a kind (``CLIP_KINDS``)."""
    name = f"clip{speed_kt:.0f}{'' if kind == 'clean' else '_' + kind}_fps{fps:g}"
    scen = yaml.safe_load((FLIGHT_SCENARIO if kind == "flight" else SCENARIO).read_text())
    if kind == "noisy":
        scen["ins_noise"] = {"position_m": 1.0, "attitude_deg": 0.05}
        scen["time_offset_s"] = 0.05
    return render_scenario(scen, out / "clips" / name, speed_kt, fps, workers, max_frames)


def _baselines(text: str) -> list[dict]:
    """The ``overrides:`` axis of a list of baselines (labels ``50m``, ``200m``)."""
    return [{"label": f"{float(b):.0f}m", "sampling.baseline_m": float(b)} for b in text.split(",")]


def campaign_groups(clips: list[tuple[Path, float, str]], args: argparse.Namespace) -> list[dict]:
    """The campaign's groups, in the order of the table: per clip, the main runs (config x
    baseline x masks), then the ablations (baseline x improvement x masks). Flight-like clips
    run ``--flight-configs`` and, with ``--flight-ablate``, default.yaml with each flight part
    flipped."""
    model = str(Path(args.model).resolve()) if args.model not in (None, "classical") else args.model
    groups = []
    for clip, _speed, kind in clips:
        noisy = kind == "noisy"
        masks = ["truth"] + ([model] if args.model and (not noisy or args.noisy_model) else [])
        configs = args.flight_configs if kind == "flight" else args.configs
        if not args.skip_main:
            groups.append({"clips": [str(clip)], "configs": configs.split(","),
                           "overrides": _baselines(args.baselines), "models": masks})
        if kind == "flight" and (args.ablate or args.flight_ablate):
            for baseline in _baselines(args.ablate_baselines):
                for _name, label, ov in flight_ablations():
                    groups.append({
                        "clips": [str(clip)],
                        "configs": [{"config": "default", "label": label, "overrides": ov}],
                        "overrides": [baseline], "models": masks,
                    })
            continue
        if kind == "flight" or not args.ablate:
            continue
        for baseline in _baselines(args.ablate_baselines):
            for imp, label, ov in ablations():
                with_model = args.model and imp in MODEL_ABLATIONS and not noisy
                groups.append({
                    "clips": [str(clip)],
                    "configs": [{"config": "default", "label": label, "overrides": ov}],
                    "overrides": [baseline],
                    "models": ["truth", model] if with_model else ["truth"],
                })
    return groups


def rss_growth_mb(run_dir: Path) -> float | None:
    """The last quarter's mean RSS over the second quarter's (after warm-up), MB."""
    with open(run_dir / "iterations.csv") as fh:
        rss = [float(r["rss_mb"]) for r in csv.DictReader(fh) if r.get("rss_mb")]
    if len(rss) < 8:
        return None
    q = len(rss) // 4
    return sum(rss[-q:]) / q - sum(rss[q : 2 * q]) / q


def result_of(row: dict, clips: dict[str, tuple[float, str]], runs: Path) -> dict:
    """A summary row as the table's result: label, speed, baseline, masks, clip kind, metrics."""
    speed, kind = clips[row["clip"]]
    m = dict(row["metrics"])
    m["wall_s"] = row.get("wall_s")
    m["rss_growth_mb"] = rss_growth_mb(runs / row["run"])
    return {"label": row["config"], "speed": speed,
            "baseline": float(row["overrides"]["sampling.baseline_m"]),
            "masks": "truth" if row["model"] == "truth" else "model", "noisy": kind == "noisy",
            "kind": kind, "metrics": m}


def _f(v: object, scale: float = 1.0, digits: int = 1, pct: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{100 * float(v):.{digits}f} %" if pct else f"{float(v) * scale:.{digits}f}"


HEADER = (
    "| config | kt | baseline m | masks | clip | inside < 7 km | inside > 11 km | "
    "worst 1 km bin < 10 km | first inside km | outliers > 1 km | wind error at 8 km m/s | "
    "it. median ms | it. p95 ms | between samples ms | real time | peak MB | RSS growth MB |"
)


def table_row(r: dict) -> str:
    m = r["metrics"]
    rt = (
        m.get("iteration_ms_median") is not None
        and m["iteration_ms_median"] < m["sample_interval_ms_median"]
    )
    kind = {"clean": "clean", "noisy": "INS noise + 50 ms", "flight": "flight-like"}[
        r.get("kind", "noisy" if r["noisy"] else "clean")
    ]
    return (
        f"| {r['label']} | {r['speed']:.0f} | {r['baseline']:.0f} | {r['masks']} | {kind} | "
        f"{_f(m.get('inside_share_lt7km'), pct=True)} | "
        f"{_f(m.get('inside_share_gt11km'), pct=True)} | "
        f"{_f(m.get('inside_share_worst_bin_lt10km'), pct=True)} | "
        f"{_f(m.get('first_inside_m'), 1e-3)} | {_f(m.get('outliers_gt1km_share'), pct=True)} | "
        f"{_f(m.get('wind_error_at_8km_ms'), digits=2)} | "
        f"{_f(m.get('iteration_ms_median'), digits=0)} | "
        f"{_f(m.get('iteration_ms_p95'), digits=0)} | "
        f"{_f(m.get('sample_interval_ms_median'), digits=0)} | {'yes' if rt else 'NO'} | "
        f"{_f(m.get('peak_rss_mb'), digits=0)} | {_f(m.get('rss_growth_mb'), digits=1)} |"
    )


def check_bars(results: list[dict], clean_against: str | None = None) -> list[str]:
    """Issue 6's bars, one line each."""
    lines = []
    for r in results:
        m = r["metrics"]
        med, gap = m.get("iteration_ms_median"), m.get("sample_interval_ms_median")
        if med is not None and gap is not None and med >= gap:
            lines.append(
                f"FAIL real time: {r['label']} {r['speed']:.0f} kt {r['baseline']:.0f} m "
                f"({med:.0f} ms >= {gap:.0f} ms)"
            )
        if m.get("peak_rss_mb") and m["peak_rss_mb"] >= 1500:
            lines.append(f"FAIL memory: {r['label']} peak {m['peak_rss_mb']:.0f} MB")
        if (
            r["label"] == "default"
            and r["baseline"] == 200
            and r.get("kind", "clean") == "clean"
            and r["masks"] == "truth"
        ):
            share, first = m.get("inside_share_lt7km"), m.get("first_inside_m")
            ok = share is not None and share >= 0.9 and first is not None and first > 10000
            lines.append(
                f"{'PASS' if ok else 'FAIL'} default 200 m {r['speed']:.0f} kt: inside < 7 km "
                f"{_f(share, pct=True)} (>= 90 %), first inside {_f(first, 1e-3)} km (> 10 km)"
            )
    if not any(line.startswith("FAIL real time") for line in lines):
        lines.append("PASS real time in every configuration")
    lines += flight_bars(results)
    lines += clean_bars(results, clean_against)
    return lines


def clean_bars(results: list[dict], against: str | None) -> list[str]:
    """Issues 12 and 24: default.yaml loses nothing on the clips without flight conditions:
    against the config labelled ``against`` (``--clean-against``: the earlier default) on the
    same clip, baseline and masks, inside < 7 km and > 11 km within 0.5 % (points) and the
    first inside cell within 300 m."""
    key = lambda r: (r["speed"], r["baseline"], r["masks"], r.get("kind"))  # noqa: E731
    base = {key(r): r["metrics"] for r in results
            if r["label"] == against and r.get("kind") in ("clean", "noisy")}
    lines = []
    for r in results:
        if r["label"] != "default" or key(r) not in base:
            continue
        m, d = r["metrics"], base[key(r)]
        diffs, ok = [], True
        for k in ("inside_share_lt7km", "inside_share_gt11km"):
            if m.get(k) is not None and d.get(k) is not None:
                delta = 100 * (m[k] - d[k])
                ok &= delta >= -0.5
                diffs.append(f"{k[13:]} {delta:+.2f} %")
        if m.get("first_inside_m") is not None and d.get("first_inside_m") is not None:
            delta = m["first_inside_m"] - d["first_inside_m"]
            ok &= delta >= -300
            diffs.append(f"first inside {delta:+.0f} m")
        lines.append(f"{'PASS' if ok else 'FAIL'} default vs {against}, {r['kind']} "
                     f"{r['speed']:.0f} kt {r['baseline']:.0f} m {r['masks']}: " + ", ".join(diffs))
    return lines


def flight_bars(results: list[dict]) -> list[str]:
    """Issue 12's bars on the flight-like clips (default.yaml, the wind not given): every 1 km
    bin from 10 km in >= 95 % inside, first inside beyond 10 km, outliers over 1 km <= 1 %,
    the wind within 1 m/s at 8 km, p95 iteration below half the time between sample frames."""
    lines = []
    for r in results:
        if r.get("kind") != "flight" or r["label"] != "default":
            continue
        m = r["metrics"]
        worst, first = m.get("inside_share_worst_bin_lt10km"), m.get("first_inside_m")
        out1, wind = m.get("outliers_gt1km_share"), m.get("wind_error_at_8km_ms")
        p95, gap = m.get("iteration_ms_p95"), m.get("sample_interval_ms_median")
        checks = [
            (worst is not None and worst >= 0.95, f"worst bin {_f(worst, pct=True)} (>= 95 %)"),
            (first is not None and first > 10000, f"first inside {_f(first, 1e-3)} km (> 10)"),
            (out1 is not None and out1 <= 0.01,
             f"outliers > 1 km {_f(out1, pct=True)} of the outside cells (<= 1 %; "
             f"{_f(m.get('outliers_gt1km_of_occupied'), pct=True, digits=2)} of all occupied)"),
            (wind is not None and wind <= 1.0, f"wind error {_f(wind, digits=2)} m/s (<= 1)"),
            (p95 is not None and gap is not None and p95 < gap / 2,
             f"p95 {_f(p95, digits=0)} ms (< {_f(gap and gap / 2, digits=0)})"),
        ]
        head = f"default, flight-like {r['speed']:.0f} kt {r['baseline']:.0f} m {r['masks']}:"
        lines.append(" ".join([head, *(("PASS " if ok else "FAIL ") + t for ok, t in checks)]))
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench-out" / "pipeline")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="250 kt only, rendered at 2.5 fps (51 m between frames, the 10 fps 50 m timing), "
        "at most --max-frames frames; no noisy clip unless --noisy",
    )
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument(
        "--fps",
        type=float,
        default=None,
        help="render at this frame rate (default 10, the paper's; 2.5 in --quick)",
    )
    ap.add_argument(
        "--model", default=None, help="also run with this segmenter (.onnx or 'classical')"
    )
    ap.add_argument("--noisy", action="store_true", help="in --quick mode, add the noisy clip")
    ap.add_argument(
        "--ablate", action="store_true", help="default.yaml with each improvement flipped"
    )
    ap.add_argument("--ablate-baselines", default="200", help="baselines of the ablation runs")
    ap.add_argument("--skip-main", action="store_true", help="only the ablation runs")
    ap.add_argument("--configs", default="paper,default")
    ap.add_argument(
        "--flight",
        action="store_true",
        help="add the flight-like clips (paper-approach-flightlike, issue 12) at each speed",
    )
    ap.add_argument("--flight-only", action="store_true", help="only the flight-like clips")
    ap.add_argument("--flight-ablate", action="store_true",
                    help="default.yaml with each flight-condition part flipped, on the "
                    "flight-like clips only (--ablate does this and the other improvements')")
    ap.add_argument("--flight-configs", default="paper,default",
                    help="configs run on the flight-like clips (the wind is never given)")
    ap.add_argument("--clean-against", default=None, metavar="LABEL",
                    help="compare default's clean and noisy rows with the config of this label "
                    "(e.g. a copy of an earlier default.yaml, labelled by its file name)")
    ap.add_argument("--baselines", default="50,200")
    ap.add_argument("--workers", type=int, default=2,
                    help="render processes, and the local cluster's worker processes")
    ap.add_argument("--threads", type=int, default=1,
                    help="onnxruntime / OpenCV threads per run (default 1: workers in parallel)")
    ap.add_argument("--scheduler", default=None,
                    help="run on the Dask cluster at this address (OUT on shared storage)")
    ap.add_argument("--speeds", default=None, help="approach speeds in kt (default 70,250)")
    ap.add_argument(
        "--noisy-model",
        action="store_true",
        help="also run the segmenter on the noisy clips (default: truth masks only there)",
    )
    args = ap.parse_args(argv)
    out = args.out.resolve()  # the campaign file names its clips; they resolve beside it
    out.mkdir(parents=True, exist_ok=True)
    speeds = (250.0,) if args.quick else (70.0, 250.0)
    if args.speeds:
        speeds = tuple(float(v) for v in args.speeds.split(","))
    fps = args.fps or (2.5 if args.quick else 10.0)
    max_frames = args.max_frames or (270 if args.quick else None)
    kinds = ["clean", "noisy"] if (not args.quick or args.noisy) else ["clean"]
    if args.flight_only:
        kinds = []
    if args.flight or args.flight_only:
        kinds.append("flight")
    clips = [(render(out, speed, kind, fps, max_frames, args.workers), speed, kind)
             for speed in speeds for kind in kinds]
    spec = {"name": "bench_pipeline", "max_frames": None, "threads": args.threads,
            "report": False, "groups": campaign_groups(clips, args)}
    spec_path = out / "bench_pipeline_campaign.yaml"
    spec_path.write_text(yaml.safe_dump(spec, sort_keys=False, allow_unicode=True))
    done = run_campaign(load_campaign(spec_path), out / "campaign", scheduler=args.scheduler,
                        workers=args.workers, echo=lambda line: print(line, flush=True))
    by_label = {c.name: (speed, kind) for c, speed, kind in clips}
    results = [result_of(r, by_label, out / "campaign" / "runs")
               for r in done.rows if r["status"] == "ok"]
    failed = [f"FAIL run {r['run']}: {r.get('error')}" for r in done.rows if r["status"] != "ok"]
    sep = "|" + "---|" * (HEADER.count("|") - 1)
    text = "\n".join([HEADER, sep, *(table_row(r) for r in results)])
    bars = failed + check_bars(results, args.clean_against)
    where = args.scheduler or f"a local cluster of {args.workers} workers"
    note = (
        f"\n\nclips: paper-approach at {fps:g} fps{' (quick)' if args.quick else ''}, "
        f"{max_frames or 'all'} frames; machine: {sys.platform}; {len(done.rows)} runs "
        f"({done.counts['reused']} reused) on {where} with {args.threads} thread(s) each, "
        f"campaign wall time {done.wall_s:.0f} s; comparison page: {done.page}\n\n"
        + "\n".join(f"- {b}" for b in bars)
        + "\n"
    )
    (out / "bench_pipeline.md").write_text(text + note)
    (out / "bench_pipeline.json").write_text(json.dumps(results, indent=1, default=str))
    print(text + note)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
