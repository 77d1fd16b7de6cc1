"""Runtime speed and memory: ms per 640x640 frame for our ``n`` model and Ultralytics' YOLOv8n-seg.

Both are ONNX files run by the same torch-free Segmenter on onnxruntime (CPU, batch 1,
``--threads`` intra-op threads). Each model is measured in a fresh process that imports only
``skysense.inference``, so the reported peak RSS is the segmenter's alone (model, session,
buffers, decoding). Rounds alternate ours / theirs so load from other processes on a shared
machine hits both alike; the best round's median is reported beside every round.

Ours comes from ``--weights`` (a skysense checkpoint) or, without it, a randomly initialised
``n`` model (same graph and cost; only the detections differ). Ultralytics' is built from
``yolov8n-seg.yaml`` (no download) and exported with its own exporter (``simplify=True``).

Usage:
    .venv/bin/python benchmarks/bench_runtime.py [--weights runs/train/best.pt] [--runs 100]
        [--warmup 10] [--threads 2] [--rounds 2] [--image frame.png]
        [--json bench-out/bench_runtime.json] [--int8 DATASET]

``--int8 DATASET`` also times our model quantised to int8 (``skysense export --int8``:
calibrated on the dataset's train images, its masks checked against the float model's on
its val images); the ratio to YOLOv8n-seg is then the int8 model's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

IMGSZ = 640
BAR_MB = 500.0


def _peak_rss_mb() -> float:
    """VmHWM of this process (ru_maxrss would carry the parent's peak across exec)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def measure(model: str, runs: int, warmup: int, threads: int, image: str | None = None) -> dict:
    """Time one model in this (fresh) process: run with ``--measure``."""
    import cv2
    import numpy as np

    from skysense.inference import Segmenter

    if image:
        img = cv2.resize(cv2.imread(image), (IMGSZ, IMGSZ), interpolation=cv2.INTER_AREA)
    else:
        rng = np.random.default_rng(0)
        img = cv2.GaussianBlur(rng.integers(0, 256, (IMGSZ, IMGSZ, 3), dtype=np.uint8), (0, 0), 4)
    seg = Segmenter(model, conf=0.25, iou=0.7, threads=threads)
    x, _ = seg.preprocess(img)
    feed = {seg._input_name: x[None]}
    names = [seg._det_name, seg._proto_name]
    for _ in range(warmup):
        seg._session.run(names, feed)
        seg(img)
    # the two are timed in separate loops: interleaved, the thread pools that the mask
    # post-processing wakes (OpenCV's) were still spinning at the next session.run and made
    # a model with detections look up to 2x slower than it is
    infer, total, n_det = [], [], 0
    for _ in range(runs):
        t0 = time.perf_counter()
        seg._session.run(names, feed)
        infer.append((time.perf_counter() - t0) * 1e3)
    for _ in range(runs):
        t0 = time.perf_counter()
        out = seg(img)
        total.append((time.perf_counter() - t0) * 1e3)
        n_det = len(out)
    return {
        "model": model,
        "input": list(seg.input_shape),
        "inference_ms_median": statistics.median(infer),
        "inference_ms_p90": sorted(infer)[int(0.9 * (len(infer) - 1))],
        "frame_ms_median": statistics.median(total),
        "detections": n_det,
        "peak_rss_mb": _peak_rss_mb(),
        "torch_loaded": "torch" in sys.modules,
    }


def export_ours(weights: Path | None, out: Path) -> Path:
    """Our n model at 640 through ``skysense.export`` (parity-checked)."""
    from skysense.export.onnx_export import export_onnx

    if weights is None:
        import torch

        from skysense.training.checkpoint import model_config_dict, save_checkpoint
        from skysense.training.config import resolve_model_config
        from skysense.training.model import create_model

        cfg = resolve_model_config("n").for_data(nc=1, in_channels=3)
        with torch.random.fork_rng():
            torch.manual_seed(0)
            model = create_model(cfg).eval()
        weights = out.with_suffix(".pt")
        save_checkpoint(weights, {"model_config": model_config_dict(cfg),
                                  "model": model.state_dict(), "names": ["cloud"],
                                  "imgsz": IMGSZ, "channels": 3})
    res = export_onnx(weights, out, imgsz=IMGSZ)
    return res.path


ULTRA_EXPORT = """
import os, sys, shutil
from ultralytics import YOLO
os.chdir(sys.argv[1])
f = YOLO("yolov8n-seg.yaml").export(format="onnx", imgsz=640, opset=17, simplify=True,
                                     verbose=False)
shutil.move(f, sys.argv[2])
"""


def export_ultralytics(tmp: Path, out: Path) -> Path:
    env = dict(os.environ, YOLO_OFFLINE="1", YOLO_AUTOINSTALL="False", YOLO_VERBOSE="False",
               YOLO_CONFIG_DIR=str(tmp / "ultralytics-settings"))
    subprocess.run([sys.executable, "-c", ULTRA_EXPORT, str(tmp), str(out)], env=env,
                   check=True, timeout=600)
    return out


def _measure_in_subprocess(model: Path, args: argparse.Namespace) -> dict:
    cmd = [sys.executable, __file__, "--measure", str(model), "--runs", str(args.runs),
           "--warmup", str(args.warmup), "--threads", str(args.threads)]
    if args.image:
        cmd += ["--image", str(args.image)]
    run = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=1200)
    return json.loads(run.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", type=Path, default=None, help="our checkpoint (default: random n)")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--image", type=Path, default=None,
                    help="frame to segment, resized to 640x640 (default: blurred noise)")
    ap.add_argument("--int8", default=None, help="dataset to calibrate an int8 copy of ours on")
    ap.add_argument("--measure", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure, args.runs, args.warmup, args.threads,
                                 str(args.image) if args.image else None)))
        return
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        models = {"skysense": export_ours(args.weights, tmp / "skysense.onnx")}
        if args.int8:
            from skysense.export.quantize import dataset_images, quantize_int8

            q = quantize_int8(models["skysense"], tmp / "skysense-int8.onnx",
                              dataset_images(args.int8, "train", 64),
                              check_images=dataset_images(args.int8, "val", 64))
            print(f"int8 ({q.scope}): cloud masks match float to pixel IoU {q.mask_iou:.3f}"
                  + "".join(f"; {s} {v:.3f}" for s, v in q.tried[:-1]), file=sys.stderr)
            models["skysense int8"] = q.path
        models["yolov8n-seg"] = export_ultralytics(tmp, tmp / "yolov8n-seg.onnx")
        rounds: dict[str, list[dict]] = {k: [] for k in models}
        for _ in range(args.rounds):
            for name, path in models.items():
                rounds[name].append(_measure_in_subprocess(path, args))
    print(f"onnxruntime CPU, batch 1, {args.threads} threads, {IMGSZ}x{IMGSZ}, median of "
          f"{args.runs} runs after {args.warmup} warm-up, best of {args.rounds} rounds")
    print(f"{'model':<13} {'inference ms':>12} {'(rounds)':>18} {'frame ms':>9} {'dets':>5} "
          f"{'peak RSS MB':>11}")
    summary = {}
    for name, rs in rounds.items():
        best = min(rs, key=lambda r: r["inference_ms_median"])
        per = "/".join(f"{r['inference_ms_median']:.1f}" for r in rs)
        rss = max(r["peak_rss_mb"] for r in rs)
        print(f"{name:<13} {best['inference_ms_median']:>12.1f} {per:>18} "
              f"{best['frame_ms_median']:>9.1f} {best['detections']:>5} {rss:>11.0f}")
        summary[name] = {"best": best, "rounds": rs, "peak_rss_mb": rss}
    key = "skysense int8" if "skysense int8" in summary else "skysense"
    ours = summary[key]["best"]["inference_ms_median"]
    theirs = summary["yolov8n-seg"]["best"]["inference_ms_median"]
    rss_ok = summary[key]["peak_rss_mb"] < BAR_MB
    verdict = "no slower" if ours <= theirs else "SLOWER"
    print(f"{key} / yolov8n-seg = {ours / theirs:.2f} ({verdict}); segmenter peak RSS "
          f"{'<' if rss_ok else '>='} {BAR_MB:.0f} MB; "
          f"torch loaded in runtime: {any(r['torch_loaded'] for v in rounds.values() for r in v)}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
