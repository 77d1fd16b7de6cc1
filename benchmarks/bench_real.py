"""Zero-shot on real sky photographs: how much of the cloud does a segmenter find?

Scores ONNX models (and the classical baseline) on a real photograph set read as its authors
publish it (SWIMSEG: ``images/`` + ``GTmaps/`` + ``metadata.csv``; any layout ``open_dataset``
reads works), by the pixels of the union cloud mask, pooled over the set:

- precision, recall, IoU and F1 at the model's own conf (its metadata's ``conf``);
- the same at the conf that maximises F1 on this set (what the best threshold could give; a
  model whose own conf is far from it was calibrated on the wrong images);
- the quartiles of the per-image IoU at the own conf (pooled figures hide images where
  nothing is found);
- pixels a dataset marks ``ignore`` count nowhere.

Each model segments every image once at ``--floor-conf`` (0.01); the union mask at any higher
conf c is the set of pixels whose best covering detection scores at least c. That equals a run
at conf c because NMS is greedy by score: which detections above c survive does not depend on
the ones below it.

    .venv/bin/python benchmarks/bench_real.py --data ~/data/swimseg \\
        --model shipped=src/skysense/assets/skysense-cloud.onnx --classical \\
        [--model NAME=FILE.onnx ...] [--split all|train|val] [--limit N] [--out bench-out/real]

Writes ``OUT/bench_real.json`` and ``.md`` (the table), ``OUT/sheet.png`` (photo, truth and each
row's mask for a few images; it holds third-party photographs, so it stays in bench-out) and
``OUT/sheet_masks.png`` (truth against prediction only: white = found, red = false cloud,
blue = missed; no photograph, so it may go in the docs). Not a test: the data set is not
shipped and timings depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from skysense.core.progress import progress
from skysense.datasets import open_dataset
from skysense.metrics import pixel_counts
from skysense.metrics.segmentation import pixel_scores

#: the confs at which pooled pixel counts are kept (the F1-maximising one is picked among them)
CONF_GRID = np.round(np.arange(0.01, 0.96, 0.01), 2)


def score_map(seg, image: np.ndarray) -> np.ndarray:
    """(H, W) float32: the highest score of a detection covering each pixel (0: none)."""
    out = seg(image)
    best = np.zeros(image.shape[:2], np.float32)
    for s, m in zip(out.scores, out.masks, strict=True):
        np.maximum(best, np.where(m, np.float32(s), np.float32(0)), out=best)
    return best


def counts_by_conf(best: np.ndarray, truth: np.ndarray, ignore: np.ndarray | None) -> np.ndarray:
    """(len(CONF_GRID), 3) int64: TP, FP, FN of the union mask at each conf of the grid."""
    keep = np.ones(truth.shape, bool) if ignore is None else ~ignore
    s_true = np.sort(best[truth & keep])
    s_false = np.sort(best[~truth & keep])
    n_true = len(s_true)
    # pixels at or above c: len - searchsorted(left)
    tp = n_true - np.searchsorted(s_true, CONF_GRID, side="left")
    fp = len(s_false) - np.searchsorted(s_false, CONF_GRID, side="left")
    return np.stack([tp, fp, n_true - tp], axis=1).astype(np.int64)


class RowScore:
    """One segmenter's pooled counts over the set, fed image by image.

    Args:
        name: the row's name.
        predict: image -> (H, W) float32 score map (``score_map``), or -> bool mask for a
            segmenter without scores (then ``conf`` is None and one operating point exists).
        conf: the row's own conf, or None.
    """

    def __init__(self, name: str, predict, conf: float | None) -> None:
        self.name, self.predict, self.conf = name, predict, conf
        self.grid = np.zeros((len(CONF_GRID), 3), np.int64)
        self.own = np.zeros(3, np.int64)
        self.per_image: list[float] = []
        self.ms: list[float] = []
        self.sheets: dict[int, np.ndarray] = {}

    def add(self, i: int, image: np.ndarray, truth: np.ndarray, ignore: np.ndarray | None,
            keep_mask: bool) -> None:
        """Segment one image and add its counts (its mask kept for the contact sheet)."""
        t0 = time.perf_counter()
        pred = self.predict(image)
        self.ms.append((time.perf_counter() - t0) * 1000)
        if self.conf is None:
            mask = pred
        else:
            self.grid += counts_by_conf(pred, truth, ignore)
            mask = pred >= self.conf
        c = pixel_counts(mask, truth, ignore)
        self.own += c
        self.per_image.append(pixel_scores(*c)["pixel_iou"])
        if keep_mask:
            self.sheets[i] = mask

    def result(self) -> dict:
        """The row: own-conf scores, per-image IoU quartiles and, with scores, the best conf."""
        row = {"name": self.name, "conf": self.conf, "images": len(self.per_image),
               "ms_per_image": float(np.median(self.ms)),
               "own": pixel_scores(*map(int, self.own)),
               "per_image_iou_quartiles": [float(q) for q in
                                           np.percentile(self.per_image, [25, 50, 75])]}
        if self.conf is not None:
            f1 = [pixel_scores(*map(int, g))["pixel_f1"] for g in self.grid]
            k = int(np.argmax(f1))
            row["best_conf"] = float(CONF_GRID[k])
            row["best"] = pixel_scores(*map(int, self.grid[k]))
            pairs = zip(CONF_GRID, self.grid, strict=True)
            row["by_conf"] = {f"{c:.2f}": pixel_scores(*map(int, g)) for c, g in pairs
                              if round(c * 100) % 5 == 0}
        row["_sheets"] = self.sheets
        return row


def evaluate(rows: list[RowScore], ds, sheet_idx: list[int]) -> list[dict]:
    """Read and decode each image once, and score every row on it."""
    keep = set(sheet_idx)
    for i in progress(range(len(ds)), total=len(ds), desc="real photographs"):
        sample = ds[i]
        truth, ignore = sample.cloud_mask, getattr(sample, "ignore", None)
        for r in rows:
            r.add(i, sample.image, truth, ignore, i in keep)
    return [r.result() for r in rows]


def _tile(img: np.ndarray, side: int) -> np.ndarray:
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    return cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)


def _overlay(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """White = cloud found, red = false cloud, blue = cloud missed, black = sky (BGR)."""
    out = np.zeros((*truth.shape, 3), np.uint8)
    out[pred & truth] = (255, 255, 255)
    out[pred & ~truth] = (40, 40, 230)
    out[~pred & truth] = (230, 120, 30)
    return out


def write_sheets(out: Path, ds, rows: list[dict], idx: list[int], side: int = 160) -> None:
    """sheet.png (photo, truth, each row) and sheet_masks.png (truth vs each row, no photo)."""
    cols, cols_masks = [], []
    for i in idx:
        s = ds[i]
        truth = s.cloud_mask
        t = _tile((truth * 255).astype(np.uint8), side)
        preds = [_tile((r["_sheets"][i] * 255).astype(np.uint8), side) for r in rows]
        cols.append(np.vstack([_tile(s.image, side), t, *preds]))
        over = [_tile(_overlay(r["_sheets"][i], truth), side) for r in rows]
        cols_masks.append(np.vstack([t, *over]))
    gap = lambda a: np.pad(a, ((0, 0), (0, 4), (0, 0)), constant_values=255)  # noqa: E731
    cv2.imwrite(str(out / "sheet.png"), np.hstack([gap(c) for c in cols]))
    cv2.imwrite(str(out / "sheet_masks.png"), np.hstack([gap(c) for c in cols_masks]))


def _fmt(s: dict) -> str:
    return (f"{s['pixel_precision']:.3f} | {s['pixel_recall']:.3f} | {s['pixel_iou']:.3f} | "
            f"{s['pixel_f1']:.3f}")


def table(rows: list[dict]) -> str:
    """The markdown table: own conf, best conf and per-image IoU quartiles per row."""
    lines = [
        "| model | conf | P | R | IoU | F1 | per-image IoU q1 / median / q3 | best conf | "
        "IoU / F1 at best conf | ms / image |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        q = " / ".join(f"{v:.2f}" for v in r["per_image_iou_quartiles"])
        conf = "-" if r["conf"] is None else f"{r['conf']:.3f}"
        b = r.get("best")
        best = "- | -" if b is None else (
            f"{r['best_conf']:.2f} | {b['pixel_iou']:.3f} / {b['pixel_f1']:.3f}")
        lines.append(f"| {r['name']} | {conf} | {_fmt(r['own'])} | {q} | {best} | "
                     f"{r['ms_per_image']:.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="the photograph set (e.g. SWIMSEG's folder)")
    ap.add_argument("--split", default="all", help="all, train or val (default: all)")
    ap.add_argument("--model", action="append", default=[], metavar="NAME=FILE.onnx")
    ap.add_argument("--classical", action="store_true", help="add the classical baseline")
    ap.add_argument("--floor-conf", type=float, default=0.01)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--limit", type=int, default=0, help="score only the first N images")
    ap.add_argument("--sheet", type=int, default=8, help="images in the contact sheets")
    ap.add_argument("--out", default="bench-out/real")
    args = ap.parse_args(argv)
    from skysense.inference import Segmenter
    from skysense.inference.classical import ClassicalSegmenter

    ds = open_dataset(args.data, args.split)
    if args.limit:
        ds = ds[: args.limit]
    idx = [int(i) for i in np.linspace(0, len(ds) - 1, min(args.sheet, len(ds)))]
    scorers = []
    for spec in args.model:
        name, _, path = spec.partition("=")
        seg = Segmenter(path or name, conf=args.floor_conf, threads=args.threads)
        scorers.append(RowScore(name, lambda im, s=seg: score_map(s, im), seg.model_conf))
    if args.classical:
        cls = ClassicalSegmenter()
        scorers.append(RowScore("classical", lambda im: cls(im).cloud_mask, None))
    rows = evaluate(scorers, ds, idx)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_sheets(out, ds, rows, idx)
    md = table(rows)
    clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    (out / "bench_real.json").write_text(json.dumps({"data": str(args.data), "split": args.split,
                                                     "rows": clean}, indent=1), "utf-8")
    (out / "bench_real.md").write_text(md + "\n", "utf-8")
    print(md)


if __name__ == "__main__":
    main()
