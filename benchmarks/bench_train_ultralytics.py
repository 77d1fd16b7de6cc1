"""Ultralytics YOLOv8n-seg trained on the same synthetic data for the same CPU time as ours.

The reference row of the segmentation table: what a user would otherwise reach for. The
network is built from ``yolov8n-seg.yaml`` (random init, nothing downloaded) and trained by
Ultralytics' own trainer with its default recipe (mosaic, its optimizer choice, its loss) at
the same input size, batch and wall-clock budget as ``bench_train.py`` (Ultralytics' ``time``
argument re-plans the epochs to end inside the budget). The final weights are exported with
Ultralytics' exporter and scored by *our* torch-free Segmenter and evaluator on the same 300
held-out images, so both rows go through one decoder and one metric implementation.

Ultralytics is a dev-only dependency (AGPL): this script is never part of the package.

    .venv/bin/python benchmarks/bench_train_ultralytics.py [--minutes 15]
        [--data bench-out/train/data] [--out bench-out/train-ultralytics] [--imgsz 320]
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

from bench_train import KEYS, PIXEL_CONF  # noqa: E402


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


def _epochs_and_seconds(results_csv: Path) -> tuple[int, float]:
    """Epochs trained and Ultralytics' own training clock, from its results.csv."""
    import csv

    with open(results_csv, newline="", encoding="utf-8") as fh:
        rows = [{k.strip(): v for k, v in r.items()} for r in csv.DictReader(fh)]
    return len(rows), float(rows[-1]["time"]) if rows else 0.0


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
    args = ap.parse_args()

    out = Path(args.out).resolve()
    data = Path(args.data)
    if not (data.is_file() or (data / "dataset.yaml").is_file()):
        sys.exit(f"{data}: no dataset.yaml; run benchmarks/bench_train.py first (it renders it)")
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    _offline_ultralytics(out)

    from ultralytics import YOLO

    from skysense.datasets import open_dataset
    from skysense.inference import Segmenter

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
    )
    wall = time.monotonic() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    weights = out / "run" / "weights" / "last.pt"
    trained = YOLO(str(weights))
    epochs, train_s = _epochs_and_seconds(out / "run" / "results.csv")
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copy(weights, Path(tmp) / "last.pt")
        onnx = Path(
            YOLO(str(Path(tmp) / "last.pt")).export(format="onnx", imgsz=args.imgsz, simplify=True)
        )
        shutil.copy(onnx, out / "yolov8n-seg.onnx")

    from skysense.metrics.evaluate import evaluate_dataset

    def score(where: str | Path) -> dict:
        val = open_dataset(where, "val")
        val = [val[i] for i in range(min(args.n_val, len(val)))]
        seg = Segmenter(out / "yolov8n-seg.onnx", conf=0.001, max_det=args.max_det)
        # Ultralytics' predict default (0.25) is its operating point: it writes no conf
        return evaluate_dataset(seg, val, {0: "cloud"}, PIXEL_CONF, args.max_det,
                                show_progress=False, operating_conf=PIXEL_CONF)

    res = score(data)
    other = {}
    for where in filter(None, args.val_data.split(",")):
        r = score(where)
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
    }
    m = report["model"]
    row = (
        f"| Ultralytics YOLOv8n-seg ({n_params / 1e6:.2f} M, {epochs} epochs) | "
        f"{m['mAP50']:.3f} | {m['mAP50_95']:.3f} | {m['precision']:.3f} | "
        f"{m['recall']:.3f} | {m['pixel_iou']:.3f} | {report['images_per_s']:.1f} | "
        f"{peak_mb / 1024:.2f} GB |"
    )
    print(row)
    (out / "bench.md").write_text(row + "\n", encoding="utf-8")
    (out / "bench.json").write_text(json.dumps(report, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
