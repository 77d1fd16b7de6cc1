"""The run folder's files besides the checkpoints: results.csv and plots/."""

from __future__ import annotations

import csv
from pathlib import Path

from skysense.core.files import open_atomic
from skysense.training.checkpoint import load_checkpoint


def write_results_csv(path: Path, history: list[dict[str, float]]) -> None:
    """One row per finished epoch, rewritten from the history each time (atomically, through
    ``skysense.core.files``), so the file always agrees with last.pt, also after a kill and a
    resume."""
    if not history:
        return
    with open_atomic(path, "w") as f:  # UTF-8, newline=""
        w = csv.DictWriter(f, fieldnames=list(history[0]))
        w.writeheader()
        for row in history:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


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
