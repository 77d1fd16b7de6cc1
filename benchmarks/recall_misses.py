"""Why a segmenter misses clouds of at least 32² px: the threshold, split, merged or not seen.

The recall bar is read at the model's own conf. This reports that recall at lower confs too
(how much a threshold could still buy), and sorts each cloud missed at the model's conf by
``skysense.metrics.recall.miss_kinds``: taken, split, merged, missed, partial, with the
median area of the clouds found and of those missed.

Not a test: a diagnostic of a model on a dataset it did not train on.

    .venv/bin/python benchmarks/recall_misses.py [--model src/skysense/assets/skysense-cloud.onnx]
        [--data bench-out/sim-towering] [--confs 0.01,0.05,0.1,0.2] [--out bench-out/misses]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from skysense.core.progress import progress
from skysense.datasets import open_dataset
from skysense.inference import Segmenter
from skysense.metrics.recall import MISS_KINDS, OperatingRecall, miss_kinds

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(REPO / "src/skysense/assets/skysense-cloud.onnx"))
    ap.add_argument("--data", default="bench-out/sim-towering")
    ap.add_argument("--split", default="val")
    ap.add_argument("--confs", default="0.01,0.05,0.1,0.2", help="lower thresholds to try")
    ap.add_argument("--out", default="bench-out/misses")
    args = ap.parse_args()

    seg = Segmenter(args.model)
    op = seg.conf
    confs = sorted({*(float(c) for c in args.confs.split(",") if c), op})
    recalls = {c: OperatingRecall(c) for c in confs}
    kinds: Counter[str] = Counter()
    areas: dict[str, list[int]] = {"found": [], "missed": []}
    data = open_dataset(args.data, args.split)
    for i in progress(range(len(data)), total=len(data), desc="misses", unit="img"):
        sample = data[i]
        pred = seg(sample.image, conf=min(confs))
        for r in recalls.values():
            r.process(sample, pred)
        gt = np.asarray(sample.masks, bool)
        if not gt.size:
            continue
        for kind, g in zip(miss_kinds(pred.masks, pred.scores, gt, op), gt, strict=True):
            if kind == "small":
                continue
            kinds[kind] += 1
            areas["found" if kind == "found" else "missed"].append(int(g.sum()))

    rows = [f"| {c:.3f}{' (the model’s)' if c == op else ''} | {r.evaluate()['recall']:.3f} |"
            for c, r in recalls.items()]
    missed = sum(kinds[k] for k in MISS_KINDS)
    med = {k: float(np.median(v)) if v else 0.0 for k, v in areas.items()}
    lines = [
        f"{args.data} ({args.split}, {len(data)} images), {Path(args.model).name}, "
        f"{kinds['found'] + missed} clouds of at least 32² px",
        "", "| conf | recall ≥ 32² px |", "|---|---|", *rows, "",
        f"Missed at conf {op:.3f}: {missed} (median area {med['missed']:.0f} px; found: "
        f"{kinds['found']}, median {med['found']:.0f} px)", "",
        "| why | clouds | share of the misses |", "|---|---|---|",
        *(f"| {k} | {kinds[k]} | {kinds[k] / max(missed, 1):.0%} |" for k in MISS_KINDS),
    ]
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "misses.md").write_text(text + "\n", encoding="utf-8")
    report = {"data": args.data, "model": args.model, "operating_conf": op,
              "recall": {f"{c:.4f}": r.evaluate()["recall"] for c, r in recalls.items()},
              "kinds": dict(kinds), "median_area": med}
    (out / "misses.json").write_text(json.dumps(report, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
