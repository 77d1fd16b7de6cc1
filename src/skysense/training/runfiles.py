"""The run folder's files besides the checkpoints: results.csv and plots/."""

from __future__ import annotations

import csv
import os
from pathlib import Path

from skysense.training.checkpoint import load_checkpoint


def write_results_csv(path: Path, history: list[dict[str, float]]) -> None:
    """One row per finished epoch, rewritten from the history each time (tmp + os.replace), so
    the file always agrees with last.pt, also after a kill and a resume."""
    if not history:
        return
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(history[0]))
        w.writeheader()
        for row in history:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    os.replace(tmp, path)


def write_plots(run: Path, names: dict[int, str], pairs: list) -> None:
    """plots/results.png (losses and metrics per epoch), plots/pr_curve.png (mask PR at IoU
    0.5, from the last validation) and plots/val_predictions.png (contours over images)."""
    from skysense.training import plots

    folder = run / "plots"
    folder.mkdir(exist_ok=True)
    plots.plot_results(run / "results.csv", folder / "results.png")
    curves = {k: v.numpy() for k, v in load_checkpoint(run / "last.pt").get("curves", {}).items()}
    if curves:
        plots.plot_pr_curve(curves, names, folder / "pr_curve.png")
    plots.save_prediction_grid(pairs, folder / "val_predictions.png")
