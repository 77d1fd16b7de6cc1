"""Plot mask mAP50 against CPU minutes from ``bench_train.py`` reports (``bench.json``).

Each report gives one line per val set it scored: its ``--curve`` marks (the last epoch ended
before each) and its final weights. Used for the curve in the README and RESULTS.md.

    .venv/bin/python benchmarks/plot_train_curve.py OUT.png LABEL=bench.json [LABEL=...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def points(report: dict) -> dict[str, list[tuple[float, float]]]:
    """Val set name -> [(CPU minutes, mask mAP50), ...] of one report, in time order."""
    out: dict[str, list[tuple[float, float]]] = {}
    for row in report.get("curve", []):
        for name, res in row.get("other", {}).items():
            out.setdefault(Path(name).name, []).append((row["minutes"], res["mAP50"]))
    end = report["train_wall_s"] / 60
    for name, res in report.get("other_val", {}).items():
        line = out.setdefault(Path(name).name, [])
        if not line or line[-1][0] < end - 1e-6:
            line.append((end, res["mAP50"]))
    return out


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dest, specs = Path(sys.argv[1]), sys.argv[2:]
    fig, ax = plt.subplots(figsize=(10, 4.2), dpi=110)
    styles = {"sim-default": "-", "sim-towering": "--"}
    names = {"sim-default": "original look", "sim-towering": "towering (never trained on)"}
    for spec in specs:
        label, path = spec.split("=", 1)
        report = json.loads(Path(path).read_text(encoding="utf-8"))
        colour = None
        for name, line in points(report).items():
            xs, ys = zip(*line, strict=True)
            (h,) = ax.plot(xs, ys, styles.get(name, ":"), marker="o", color=colour,
                           label=f"{label}: {names.get(name, name)}")
            colour = h.get_color()
    ax.axhline(0.6, color="grey", lw=0.8)
    ax.text(1, 0.61, "bar: 0.6 (the paper's MLAD-C figure)", fontsize=8, color="grey")
    ax.set_xlabel("CPU minutes of training (2 cores)")
    ax.set_ylabel("mask mAP50 on held-out images")
    ax.set_xlim(0, 65)
    ax.set_ylim(0, 0.75)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the lines
    fig.tight_layout()
    dest.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(dest)


if __name__ == "__main__":
    main()
