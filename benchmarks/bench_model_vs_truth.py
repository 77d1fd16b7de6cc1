"""How much of the true-mask estimate survives when a model segments: per 1 km range bin.

Reads a ``bench_pipeline.py --model ...`` output folder and pairs every clean run made with the
model's masks with the same configuration made with the clip's true masks. For each pair and
each 1 km bin of distance to the nearest cloud below ``--max-km``, the mean occupied cells per
sample frame of the model run over the truth run's, and the first-inside distances. Bars
(issue 11): at least 90 % in every bin, first inside within 500 m of the truth run's.

    .venv/bin/python benchmarks/bench_model_vs_truth.py bench-out/pipeline [--max-km 10]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from collections import defaultdict
from pathlib import Path


def cells_per_bin(run: Path, max_km: float) -> dict[int, float]:
    """1 km bin (floor of km to the nearest cloud) -> mean occupied cells per sample frame."""
    sums: dict[int, list[float]] = defaultdict(list)
    with open(run / "iterations.csv", newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            d, cells = row.get("dist_nearest_cloud_m"), row.get("occupied_cells")
            if not d or not cells or float(d) >= max_km * 1000:
                continue
            sums[int(float(d) // 1000)].append(float(cells))
    return {k: sum(v) / len(v) for k, v in sums.items()}


def compare(truth: Path, model: Path, max_km: float) -> dict:
    """Per-bin ratios and first-inside distances of one (truth, model) pair of runs."""
    t, m = cells_per_bin(truth, max_km), cells_per_bin(model, max_km)
    ratios = {k: (m.get(k, 0.0) / t[k]) for k in sorted(t) if t[k] > 0}
    ft = json.loads((truth / "metrics.json").read_text())["first_inside_m"]
    fm = json.loads((model / "metrics.json").read_text())["first_inside_m"]
    gap = abs(ft - fm) if ft is not None and fm is not None else math.inf
    return {"ratios": ratios, "min_ratio": min(ratios.values(), default=math.nan),
            "first_inside_truth_m": ft, "first_inside_model_m": fm, "first_gap_m": gap}


def pairs(out: Path) -> list[tuple[str, tuple[str, str, str], Path, Path]]:
    """(name, (config, kt, baseline m), truth run, model run) of every clean model run.

    Reads the campaign layout (``OUT/campaign/runs/CLIP__CONFIG__BASELINE__MODEL__sN``, clean
    clips only: ``clip<kt>_fps<f>``) or the older sequential one (``OUT/runs/CONFIG_<kt>kt_
    <b>m_model``).
    """
    found = []
    camp = out / "campaign" / "runs"
    if camp.is_dir():
        for model in sorted(camp.iterdir()):
            clip, config, base, masks, seed = model.name.split("__")
            truth = model.with_name("__".join((clip, config, base, "truth", seed)))
            kind = clip.split("_")
            if masks == "truth" or not truth.is_dir() or len(kind) != 2:
                continue  # the noisy and flight-like clips are issue 12's
            found.append((model.name, (config, kind[0].removeprefix("clip"),
                                       base.removesuffix("m")), truth, model))
        return found
    for model in sorted((out / "runs").glob("*_model")):
        truth = model.with_name(model.name[: -len("_model")] + "_truth")
        if truth.is_dir():
            label, kt, base = model.name.split("_")[:3]
            found.append((model.name, (label, kt[:-2], base[:-1]), truth, model))
    return found


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--max-km", type=float, default=10.0)
    args = ap.parse_args()
    lines = [
        "| config | kt | baseline m | worst 1 km bin < 10 km (model / truth cells) | bins "
        "| first inside truth / model km | bars |",
        "|---|---|---|---|---|---|---|",
    ]
    report = {}
    for name, (label, kt, base), truth, model in pairs(args.out):
        c = compare(truth, model, args.max_km)
        report[name] = c
        ok = c["min_ratio"] >= 0.9 and c["first_gap_m"] <= 500
        bins = " ".join(f"{k}:{v:.0%}" for k, v in c["ratios"].items())
        lines.append(
            f"| {label} | {kt} | {base} | {c['min_ratio']:.0%} | {bins} | "
            f"{c['first_inside_truth_m'] / 1000:.1f} / {c['first_inside_model_m'] / 1000:.1f} "
            f"| {'met' if ok else 'NOT met'} |"
        )
    text = "\n".join(lines)
    print(text)
    (args.out / "model_vs_truth.md").write_text(text + "\n", encoding="utf-8")
    (args.out / "model_vs_truth.json").write_text(json.dumps(report, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
