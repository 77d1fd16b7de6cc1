"""Ultralytics YOLOv8n-seg trained on the same synthetic data for the same CPU time as ours.

The reference row of the segmentation table: what a user would otherwise reach for. The
network is built from ``yolov8n-seg.yaml`` (random init, nothing downloaded) and trained by
Ultralytics' own trainer with its default recipe (mosaic, its optimizer choice, its loss) at
the same input size, batch and wall-clock budget as ``bench_train.py`` (Ultralytics' ``time``
argument re-plans the epochs to end inside the budget). The final weights are exported with
Ultralytics' exporter and scored by *our* torch-free Segmenter and evaluator on the same 300
held-out images, so both rows go through one decoder and one metric implementation.

``--curve 5,15,30,60`` has Ultralytics keep every epoch's weights (``save_period=1``) and
scores, for each mark, the last epoch its own clock (results.csv's ``time``) ended before it,
as ``bench_train.py --curve`` does for ours: mask mAP50 against CPU minutes within one run.

Ultralytics is a dev-only dependency (AGPL): this script is never part of the package.

    .venv/bin/python benchmarks/bench_train_ultralytics.py [--minutes 15]
        [--data bench-out/train/data] [--out bench-out/train-ultralytics] [--imgsz 320]
        [--val-data DIR[,DIR...]] [--curve 5,15,30,60]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_train import KEYS, PIXEL_CONF, _curve_lines, mark_epochs  # noqa: E402


def _offline_ultralytics(out: Path) -> None:
    """Keep Ultralytics offline and its settings in the benchmark's folder (before importing)."""
    cfg_dir = out / "yolo-config"
    cfg_dir.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("YOLO_CONFIG_DIR", str(cfg_dir))
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_AUTOINSTALL", "False")
    os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")


def _subset_yaml(data: Path, n_train: int, work: Path) -> Path:
    """A dataset yaml naming the first ``n_train`` training images (the ones ours trains on)."""
    import yaml

    from skysense.datasets import open_dataset

    train = open_dataset(data, "train")
    paths = [str(Path(train[i].path).resolve()) for i in range(min(n_train, len(train)))]
    listing = work / "train.txt"
    listing.write_text("\n".join(paths) + "\n", encoding="utf-8")
    val = open_dataset(data, "val")
    spec = {  # absolute paths: Ultralytics resolves a relative 'path' against the cwd
        "path": str(work.resolve()),
        "train": str(listing.resolve()),
        "val": str(Path(val[0].path).resolve().parent),
        "names": {0: "cloud"},
    }
    out = work / "data.yaml"
    out.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    return out


def _epoch_ends(results_csv: Path) -> list[float]:
    """Ultralytics' own training clock (seconds) at the end of each epoch, from its results.csv."""
    import csv

    with open(results_csv, newline="", encoding="utf-8") as fh:
        rows = [{k.strip(): v for k, v in r.items()} for r in csv.DictReader(fh)]
    return [float(r["time"]) for r in rows]


def _export(weights: Path, imgsz: int, dest: Path) -> Path:
    """Ultralytics' own ONNX export of one checkpoint (in a scratch folder), copied to ``dest``."""
    from ultralytics import YOLO

    with tempfile.TemporaryDirectory() as tmp:
        shutil.copy(weights, Path(tmp) / "w.pt")
        onnx = Path(YOLO(str(Path(tmp) / "w.pt")).export(format="onnx", imgsz=imgsz, simplify=True))
        shutil.copy(onnx, dest)
    return dest


def _score(onnx: Path, where: str | Path, n_val: int, max_det: int) -> dict:
    """Our Segmenter and evaluator on ``where``'s val split, read at Ultralytics' predict conf."""
    from skysense.datasets import open_dataset
    from skysense.inference import Segmenter
    from skysense.metrics.evaluate import evaluate_dataset

    val = open_dataset(where, "val")
    val = [val[i] for i in range(min(n_val, len(val)))]
    seg = Segmenter(onnx, conf=0.001, max_det=max_det)
    # Ultralytics' predict default (0.25) is its operating point: it writes no conf
    return evaluate_dataset(seg, val, {0: "cloud"}, PIXEL_CONF, max_det,
                            show_progress=False, operating_conf=PIXEL_CONF)


def _curve(out: Path, ends_s: list[float], args: argparse.Namespace, data: Path) -> list[dict]:
    """Score the last epoch ended before each minute mark, on the val split and ``--val-data``."""
    rows: list[dict] = []
    for mark, i in mark_epochs([t / 60 for t in ends_s], args.curve):
        # Ultralytics names an epoch's file by its 0-based index: results.csv's k is epoch{k-1}
        onnx = _export(out / "run" / "weights" / f"epoch{i}.pt", args.imgsz,
                       out / f"epoch{i + 1:03d}.onnx")
        res = _score(onnx, data, args.n_val, args.max_det)
        other = {o: _score(onnx, o, args.n_val, args.max_det)
                 for o in filter(None, args.val_data.split(","))}
        rows.append({"mark_min": mark, "minutes": ends_s[i] / 60, "epoch": i + 1,
                     **{k: res[k] for k in KEYS}, "other": other})
        print(f"curve: {ends_s[i] / 60:.1f} min (epoch {i + 1}) mask mAP50 {res['mAP50']:.3f}"
              + "".join(f", {o} {r['mAP50']:.3f}" for o, r in other.items()), file=sys.stderr)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--data", default="bench-out/train/data")
    ap.add_argument("--out", default="bench-out/train-ultralytics")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--n-train", type=int, default=1000)
    ap.add_argument("--n-val", type=int, default=300)
    ap.add_argument("--max-det", type=int, default=100)
    ap.add_argument("--val-data", default="", help="more datasets to score on (comma-separated)")
    ap.add_argument("--curve", default="", help="minute marks for the accuracy-time curve")
    args = ap.parse_args()

    out = Path(args.out).resolve()
    data = Path(args.data)
    if not (data.is_file() or (data / "dataset.yaml").is_file()):
        sys.exit(f"{data}: no dataset.yaml; run benchmarks/bench_train.py first (it renders it)")
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    _offline_ultralytics(out)

    from ultralytics import YOLO

    data_yaml = _subset_yaml(data, args.n_train, out)
    model = YOLO("yolov8n-seg.yaml")
    t0 = time.monotonic()
    model.train(
        data=str(data_yaml),
        imgsz=args.imgsz,
        batch=args.batch,
        time=args.minutes / 60,
        epochs=100,
        device="cpu",
        workers=0,
        pretrained=False,
        amp=False,
        plots=False,
        val=False,
        project=str(out),
        name="run",
        exist_ok=True,
        seed=0,
        deterministic=False,
        verbose=False,
        save_period=1 if args.curve else -1,
    )
    wall = time.monotonic() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    weights = out / "run" / "weights" / "last.pt"
    trained = YOLO(str(weights))
    ends_s = _epoch_ends(out / "run" / "results.csv")
    epochs, train_s = len(ends_s), (ends_s[-1] if ends_s else 0.0)
    onnx = _export(weights, args.imgsz, out / "yolov8n-seg.onnx")
    curve = _curve(out, ends_s, args, data) if args.curve else []

    res = _score(onnx, data, args.n_val, args.max_det)
    other = {}
    for where in filter(None, args.val_data.split(",")):
        r = _score(onnx, where, args.n_val, args.max_det)
        other[where] = {k: r[k] for k in (*KEYS, "operating_recall_large")} | {
            "operating_conf": PIXEL_CONF}
    n_params = sum(p.numel() for p in trained.model.parameters())
    report = {
        "data": str(data),
        "train_images": args.n_train,
        "val_images": res["images"],
        "imgsz": args.imgsz,
        "minutes": args.minutes,
        "train_wall_s": wall,
        "epochs_done": epochs,
        "train_s": train_s,
        "images_per_s": epochs * args.n_train / max(train_s, 1e-9),
        "peak_rss_mb": peak_mb,
        "params": n_params,
        "model": {k: res[k] for k in (*KEYS, "box_mAP50")},
        "other_val": other,
        "curve": curve,
    }
    m = report["model"]
    row = (
        f"| Ultralytics YOLOv8n-seg ({n_params / 1e6:.2f} M, {epochs} epochs) | "
        f"{m['mAP50']:.3f} | {m['mAP50_95']:.3f} | {m['precision']:.3f} | "
        f"{m['recall']:.3f} | {m['pixel_iou']:.3f} | {report['images_per_s']:.1f} | "
        f"{peak_mb / 1024:.2f} GB |"
    )
    print(row)
    (out / "bench.md").write_text("\n".join([row, *_curve_lines(curve)]) + "\n", encoding="utf-8")
    (out / "bench.json").write_text(json.dumps(report, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
