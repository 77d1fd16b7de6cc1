"""The run folder's plots: loss and metric curves, precision-recall, sample predictions."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from skysense.datasets.sample import Sample
from skysense.formats.segmentation import Segmentation


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_results(path: Path) -> list[dict[str, float]]:
    """results.csv as a list of rows of floats."""
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def plot_results(results_csv: Path, out: Path) -> Path:
    """Training losses and validation metrics against the epoch (one panel each)."""
    rows = read_results(results_csv)
    plt = _pyplot()
    skip = ("epoch", "time_s", "train_s", "images", "lr")
    keys = [k for k in rows[0] if k not in skip] if rows else []
    ncol = 4
    nrow = max(1, (len(keys) + ncol - 1) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow), squeeze=False)
    epochs = [r["epoch"] for r in rows]
    for ax, k in zip(axes.ravel(), keys, strict=False):
        ax.plot(epochs, [r[k] for r in rows], marker=".")
        ax.set_title(k, fontsize=9)
        ax.set_xlabel("epoch", fontsize=8)
    for ax in axes.ravel()[len(keys) :]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_pr_curve(curves: dict[str, np.ndarray], names: dict[int, str], out: Path) -> Path:
    """Mask precision against recall at IoU 0.5, per class, with AP50 in the legend."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 4))
    for i, c in enumerate(curves["classes"]):
        ap = float(curves["ap"][i, 0]) if len(curves["ap"]) else 0.0
        ax.plot(
            curves["x"],
            curves["precision_recall"][i],
            label=f"{names.get(int(c), c)} AP50 {ap:.3f}",
        )
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_title("mask precision-recall (IoU 0.5)")
    if len(curves["classes"]):
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def draw_prediction(sample: Sample, pred: Segmentation, conf: float = 0.25) -> np.ndarray:
    """The image with ground-truth contours (green) and predicted contours (red) above ``conf``."""
    img = sample.image
    canvas = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
    thick = max(1, round(max(canvas.shape[:2]) / 300))
    for m in np.asarray(sample.masks):
        contours, _ = cv2.findContours(
            m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
        )
        cv2.drawContours(canvas, contours, -1, (0, 200, 0), thick)
    for m, s in zip(pred.masks, pred.scores, strict=True):
        if s < conf:
            continue
        contours, _ = cv2.findContours(
            m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
        )
        cv2.drawContours(canvas, contours, -1, (0, 0, 255), thick)
    return canvas


def save_prediction_grid(
    pairs: Sequence[tuple[Sample, Segmentation]], out: Path, width: int = 320
) -> Path | None:
    """Up to 8 drawn predictions side by side (2 rows), each scaled to ``width`` px wide."""
    if not pairs:
        return None
    tiles = []
    for s, p in list(pairs)[:8]:
        t = draw_prediction(s, p)
        h = max(1, round(t.shape[0] * width / t.shape[1]))
        tiles.append(cv2.resize(t, (width, h), interpolation=cv2.INTER_AREA))
    h = max(t.shape[0] for t in tiles)
    tiles = [
        cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT, value=(0, 0, 0))
        for t in tiles
    ]
    per_row = (len(tiles) + 1) // 2 if len(tiles) > 4 else len(tiles)
    rows = [np.hstack(tiles[i : i + per_row]) for i in range(0, len(tiles), per_row)]
    if len(rows) > 1 and rows[1].shape[1] < rows[0].shape[1]:
        rows[1] = cv2.copyMakeBorder(
            rows[1], 0, 0, 0, rows[0].shape[1] - rows[1].shape[1], cv2.BORDER_CONSTANT
        )
    cv2.imwrite(str(out), np.vstack(rows))
    return out
