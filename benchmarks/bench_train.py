"""Training benchmark: the "n" (or ``--model s``) model on 1,000 synthetic images, fixed budget.

Renders (``skysense.sim.render_dataset``) or reuses 1,000 training + 300 held-out synthetic
images, measures training throughput with a short calibration run, plans the number of epochs
so the cosine schedule ends inside the budget (default 15 min), trains (``configs/train/
cpu_small.yaml``, validation during training on a small subset only), then evaluates the final
EMA weights (``last.pt``, no selection on the held-out images) and the classical baseline on all
300 held-out images with the same evaluator as ``skysense eval``. Prints a markdown table and
writes ``bench.json`` and ``bench.md`` into ``--out``.

Not a test: figures depend on the machine and on what else runs on it.

    .venv/bin/python benchmarks/bench_train.py [--minutes 15] [--out bench-out/train]
        [--data DIR] [--imgsz 320 | --imgsz 288,384] [--threads 0] [--model lite0]
        [--val-data DIR[,DIR...]] [--curve 5,15,30,60]

``--val-data`` scores the model on other datasets' val splits too (a held-out style);
``--curve`` keeps every epoch's weights and scores, for each mark, the last epoch that ended
before it: mask mAP50 against CPU minutes within one run whose schedule is planned for the
whole budget (a lower bound for a run planned for the shorter one).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import shutil
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: score an instance needs to count in the pixel metrics (``skysense eval``'s default)
PIXEL_CONF = 0.25
KEYS = (
    "precision",
    "recall",
    "mAP50",
    "mAP50_95",
    "pixel_iou",
    "pixel_precision",
    "pixel_recall",
    "ms_per_image",
)


def _dataset(args: argparse.Namespace) -> Path:
    if args.data is not None:
        return Path(args.data)
    data = Path(args.out) / "data"
    if (data / "dataset.yaml").is_file():
        return data
    from skysense.sim import render_dataset

    n = args.n_train + args.n_val
    w, h = (int(v) for v in args.size.lower().split("x"))
    print(f"rendering {n} images ({args.size}) into {data} ...", file=sys.stderr)
    render_dataset(data, n, size=(w, h), seed=args.seed, val_frac=args.n_val / n)
    return data


def _calibration_data(data: Path, n_train: int, n: int, dest: Path) -> Path:
    """A dataset yaml whose train split lists ``n`` images spread evenly over the first ``n_train``.

    A step costs more the more clouds its images hold (one mask loss per cloud), and a mixed
    dataset's first images are often one source: ``mix-towering`` lists the original look
    (about 7 clouds an image) before the styled images (about 20). Calibrated on its first
    images, the ``n`` model planned 21 epochs at 12.6 images/s for 60 minutes and then trained
    at 8.2, so the budget stopped it before its schedule annealed.
    """
    import yaml

    from skysense.datasets import open_dataset
    from skysense.datasets.layout import resolve_layout

    train, val = open_dataset(data, "train"), open_dataset(data, "val")
    total = min(n_train, len(train)) if n_train > 0 else len(train)
    m = min(n, total)
    picks = sorted({round(k * (total - 1) / max(m - 1, 1)) for k in range(m)})
    dest.mkdir(parents=True, exist_ok=True)
    for name, items in (("train", [train[i] for i in picks]),
                        ("val", [val[i] for i in range(len(val))])):
        (dest / f"{name}.txt").write_text(
            "".join(f"{Path(it.path).resolve()}\n" for it in items), encoding="utf-8")
    layout = resolve_layout(data)
    spec = {"path": str(dest.resolve()), "train": "train.txt", "val": "val.txt",
            "names": dict(enumerate(layout.names))}
    if layout.channels:
        spec["channels"] = layout.channels
    out = dest / "dataset.yaml"
    out.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    return out


def _score(weights: Path, data: str | Path, names: dict, n_val: int, max_det: int) -> dict:
    """Mask and pixel figures of a checkpoint on a dataset's val split (skysense eval's code)."""
    from skysense.datasets import open_dataset
    from skysense.formats.model import conf_from_metrics
    from skysense.metrics.evaluate import evaluate_dataset
    from skysense.training.checkpoint import load_checkpoint
    from skysense.training.predict import TorchSegmenter

    val = open_dataset(data, "val")
    val = [val[i] for i in range(min(n_val, len(val)))]
    # the checkpoint's operating point (what its export carries, calibrated on its own val
    # split): pixel figures and the recall of large clouds are read there
    op = conf_from_metrics(load_checkpoint(weights).get("metrics", {})) or PIXEL_CONF
    seg = TorchSegmenter(weights, conf=0.001, max_det=max_det)
    res = evaluate_dataset(
        seg, val, names, op, max_det, show_progress=False, by_size=True, operating_conf=op
    )
    return {k: res[k] for k in (*KEYS, "box_mAP50", "operating_recall_large")} | {
        "by_size": res["by_size"], "operating_conf": op}


def mark_epochs(ends_min: list[float], marks: str) -> list[tuple[float, int]]:
    """(mark, 0-based epoch) for each minute mark in ``marks`` ("5,15,30"): the last epoch
    that ended by it; a mark before the first epoch's end, or on the same epoch as the one
    before it, gives no pair. Shared with ``bench_train_ultralytics.py --curve``."""
    pairs: list[tuple[float, int]] = []
    for mark in sorted(float(m) for m in marks.split(",") if m):
        done = [i for i, t in enumerate(ends_min) if t <= mark + 1e-9]
        if done and not (pairs and pairs[-1][1] == done[-1]):
            pairs.append((mark, done[-1]))
    return pairs


def _curve(
    run: Path, history: list[dict], args: argparse.Namespace, data: Path, names: dict
) -> list[dict]:
    """Score the last epoch ended before each minute mark (and the final one) on the val split."""
    ends = [sum(r["time_s"] for r in history[: i + 1]) / 60 for i in range(len(history))]
    rows = []
    for mark, i in mark_epochs(ends, args.curve):
        weights = run / "epochs" / f"epoch{i + 1:03d}.pt"
        res = _score(weights, data, names, args.n_val, args.max_det)
        # the other val sets too: the in-distribution and held-out curves come from the same run
        other = {o: _score(weights, o, names, args.n_val, args.max_det)
                 for o in filter(None, args.val_data.split(","))}
        rows.append({"mark_min": mark, "minutes": ends[i], "epoch": i + 1, **res, "other": other})
        print(f"curve: {ends[i]:.1f} min (epoch {i + 1}) mask mAP50 {res['mAP50']:.3f}"
              + "".join(f", {o} {r['mAP50']:.3f}" for o, r in other.items()), file=sys.stderr)
    return rows


def _extra_lines(extra: dict) -> list[str]:
    if not extra:
        return []
    lines = ["", "| other val set | mask mAP50 | mask mAP50-95 | precision | recall | pixel IoU "
             "| recall ≥32² px at conf |", "|---|---|---|---|---|---|---|"]
    for name, r in extra.items():
        lines.append(f"| {name} | {r['mAP50']:.3f} | {r['mAP50_95']:.3f} | {r['precision']:.3f} "
                     f"| {r['recall']:.3f} | {r['pixel_iou']:.3f} "
                     f"| {r['operating_recall_large']:.3f} at {r['operating_conf']:.3f} |")
    return [*lines, ""]


def _curve_lines(curve: list[dict]) -> list[str]:
    if not curve:
        return []
    others = list(curve[0].get("other", {}))
    lines = ["", "| CPU minutes | epoch | mask mAP50 | mask mAP50-95 | pixel IoU |"
             + "".join(f" {o} mAP50 | {o} pixel IoU |" for o in others),
             "|---|---|---|---|---|" + "---|---|" * len(others)]
    for r in curve:
        lines.append(f"| {r['minutes']:.1f} | {r['epoch']} | {r['mAP50']:.3f} | "
                     f"{r['mAP50_95']:.3f} | {r['pixel_iou']:.3f} |"
                     + "".join(f" {o['mAP50']:.3f} | {o['pixel_iou']:.3f} |"
                               for o in r.get("other", {}).values()))
    return [*lines, ""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0, help="training wall-clock budget")
    ap.add_argument("--out", default="bench-out/train")
    ap.add_argument("--data", default=None, help="reuse this dataset (train/ and val/ splits)")
    ap.add_argument("--config", default=str(REPO / "configs" / "train" / "cpu_small.yaml"))
    ap.add_argument(
        "--imgsz", default=None, help="input side, or H,W (e.g. 288,384); default: the recipe's"
    )
    ap.add_argument(
        "--model", default=None, help="model size (configs/model/NAME.yaml); default: the recipe's"
    )
    ap.add_argument("--n-train", type=int, default=1000)
    ap.add_argument("--n-val", type=int, default=300)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--threads",
        type=int,
        default=0,
        help="torch threads (0 = calibrate 1 and one per core, keep the faster)",
    )
    ap.add_argument("--calib-steps", type=int, default=4)
    ap.add_argument("--val-during", type=int, default=30, help="val images scored each epoch")
    ap.add_argument("--max-det", type=int, default=100)
    ap.add_argument("--val-data", default="", help="more datasets to score on (comma-separated)")
    ap.add_argument("--curve", default="", help="minute marks for the accuracy-time curve")
    ap.add_argument("--weights", default="", help="start from this checkpoint (a fine-tune)")
    ap.add_argument("--lr0", type=float, default=0.0, help="peak learning rate (0: the recipe's)")
    ap.add_argument("--no-classical", action="store_true", help="do not score the baseline")
    args = ap.parse_args()

    import torch

    from skysense.datasets import open_dataset
    from skysense.inference.classical import ClassicalSegmenter
    from skysense.metrics import format_sizes
    from skysense.metrics.evaluate import evaluate_dataset
    from skysense.training.checkpoint import load_model
    from skysense.training.config import load_train_config
    from skysense.training.model import count_parameters
    from skysense.training.rundata import open_training_data
    from skysense.training.trainer import train

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = _dataset(args)
    td = open_training_data(data, args.n_train, args.n_val)
    n_train = len(td.train)
    over = {"max_images": args.n_train, "max_val_images": args.val_during, "threads": args.threads}
    if args.imgsz:
        sides = [int(v) for v in args.imgsz.split(",")]
        over["imgsz"] = sides[0] if len(sides) == 1 else sides
    if args.model:
        over["model"] = args.model
    if args.weights:
        over["weights"] = args.weights
    if args.lr0:
        over["lr0"] = args.lr0
    cfg = load_train_config(args.config, overrides=over)

    # calibration: a few steps and one small validation per thread count, to pick the faster
    # (on a shared machine one thread often beats two) and plan the epochs in the budget; with
    # the sample cache on, a second calibration epoch measures the cached (steady) speed
    t0 = time.monotonic()
    best = None
    cores = torch.get_num_threads()
    for threads in [args.threads] if args.threads else sorted({1, cores}):
        calib = out / f"calib{threads}"
        shutil.rmtree(calib, ignore_errors=True)
        calib_data = _calibration_data(data, args.n_train, args.calib_steps * cfg.batch,
                                       out / "calib-data")
        ccfg = load_train_config(
            args.config,
            overrides={
                **over,
                "epochs": 2 if cfg.cache else 1,
                "plot_samples": 0,
                "threads": threads,
                "max_images": args.calib_steps * cfg.batch,
            },
        )
        hist = train(ccfg, data=calib_data, out=calib, show_progress=False).history
        first_ips = hist[0]["images"] / hist[0]["train_s"]
        ips = hist[-1]["images"] / hist[-1]["train_s"]
        print(
            f"calibration with {threads} thread(s): {first_ips:.2f} images/s first epoch, "
            f"{ips:.2f} after",
            file=sys.stderr,
        )
        if best is None or ips > best[1]:
            best = (threads, ips, first_ips, hist[-1]["time_s"] - hist[-1]["train_s"])
    calib_s = time.monotonic() - t0
    threads, ips, first_ips, val_s = best
    over["threads"] = threads
    budget_s = args.minutes * 60
    # the first epoch runs at first_ips (files read and resized), the others at ips
    first_extra = n_train / first_ips - n_train / ips
    epochs = max(1, math.floor((budget_s - first_extra) / (n_train / ips + val_s)))
    print(
        f"calibration: {ips:.1f} images/s (first epoch {first_ips:.1f}), validation "
        f"{val_s:.1f} s -> {epochs} epochs in {args.minutes:g} min",
        file=sys.stderr,
    )

    run = out / "run"
    shutil.rmtree(run, ignore_errors=True)
    cfg = load_train_config(
        args.config,
        overrides={
            **over,
            "epochs": epochs,
            "time_budget_min": args.minutes,
            "save_epochs": bool(args.curve),
        },
    )
    t0 = time.monotonic()
    result = train(cfg, data=data, out=run)
    wall = time.monotonic() - t0
    trained = sum(r["train_s"] for r in result.history)
    images = sum(r["images"] for r in result.history)
    peak_train_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    val = open_dataset(data, "val")
    val = [val[i] for i in range(min(args.n_val, len(val)))]
    names = dict(enumerate(td.names))
    net = _score(run / "last.pt", data, names, args.n_val, args.max_det)
    classical = {k: float("nan") for k in KEYS} if args.no_classical else evaluate_dataset(
        ClassicalSegmenter(), val, names, PIXEL_CONF, args.max_det, show_progress=False
    )
    extra = {}
    for other in filter(None, args.val_data.split(",")):
        extra[other] = _score(run / "last.pt", other, names, args.n_val, args.max_det)
    curve = _curve(run, result.history, args, data, names) if args.curve else []
    params = count_parameters(load_model(run / "last.pt"))
    report = {
        "data": str(data),
        "train_images": n_train,
        "val_images": len(val),
        "imgsz": cfg.imgsz,
        "minutes": args.minutes,
        "epochs_planned": epochs,
        "epochs_done": len(result.history),
        "train_wall_s": wall,
        "train_step_s": trained,
        "images_per_s": images / max(trained, 1e-9),
        "calibration_s": calib_s,
        "peak_rss_mb": peak_train_mb,
        "params": params,
        "torch_threads": threads,
        "model_name": str(cfg.model),
        "model": {k: v for k, v in net.items() if k != "by_size"},
        "model_by_size": net["by_size"],
        "classical": {k: classical[k] for k in KEYS},
        "bar_mAP50": 0.6,
        "other_val": extra,
        "curve": curve,
    }
    peak_gb = report["peak_rss_mb"] / 1024
    lines = [
        f"Training benchmark: {cfg.model} model ({report['params'] / 1e6:.2f} M params), "
        f"{n_train} train / "
        f"{len(val)} held-out synthetic images, imgsz {cfg.imgsz}, {args.minutes:g} min budget, "
        f"{report['epochs_done']} epochs, {report['torch_threads']} torch threads",
        "",
        "| model | mask mAP50 | mask mAP50-95 | precision | recall | pixel IoU | train img/s "
        "| peak RSS |",
        "|---|---|---|---|---|---|---|---|",
        f"| skysense {cfg.model} | {net['mAP50']:.3f} | {net['mAP50_95']:.3f} | "
        f"{net['precision']:.3f} | "
        f"{net['recall']:.3f} | {net['pixel_iou']:.3f} | {report['images_per_s']:.1f} | "
        f"{peak_gb:.2f} GB |",
        f"| classical baseline | {classical['mAP50']:.3f} | {classical['mAP50_95']:.3f} | "
        f"{classical['precision']:.3f} | {classical['recall']:.3f} | "
        f"{classical['pixel_iou']:.3f} | - | - |",
        "",
        format_sizes(net["by_size"]),
        "",
        *_extra_lines(extra),
        *_curve_lines(curve),
        f"bar: mask mAP50 >= 0.6 -> {'met' if net['mAP50'] >= 0.6 else 'NOT met'}; "
        f"peak memory < 6 GB -> {'met' if peak_gb < 6 else 'NOT met'}",
    ]
    text = "\n".join(lines)
    print(text)
    (out / "bench.md").write_text(text + "\n", encoding="utf-8")
    (out / "bench.json").write_text(json.dumps(report, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
