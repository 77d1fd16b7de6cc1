"""``skysense eval``: instance and pixel metrics of a segmenter on a labelled dataset split."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import click

from skysense.core.errors import ConfigError, DataError, ModelFormatError

#: The rows of the printed table: (label, mask key, box key).
TABLE_ROWS = (
    ("precision", "precision", "box_precision"),
    ("recall", "recall", "box_recall"),
    ("mAP50", "mAP50", "box_mAP50"),
    ("mAP50-95", "mAP50_95", "box_mAP50_95"),
    ("mAP50 (COCO integration)", "coco_mAP50", "box_coco_mAP50"),
    ("mAP50-95 (COCO integration)", "coco_mAP50_95", "box_coco_mAP50_95"),
)


def build_predictor(model: str, conf: float, iou: float, imgsz: int | None, max_det: int) -> Any:
    """The segmenter behind ``--model``: ``classical``, a ``.onnx`` file or a ``.pt`` checkpoint.

    The model modules are imported here, lazily, so ``eval --model classical`` and ONNX
    evaluation never import torch.

    Raises:
        DataError: the model file does not exist.
        ModelFormatError: an unknown model kind, or that kind's runtime is not installed.
    """
    if model == "classical":
        from skysense.inference.classical import ClassicalSegmenter

        return ClassicalSegmenter()
    path = Path(model)
    suffix = path.suffix.lower()
    if suffix not in (".onnx", ".pt"):
        raise ModelFormatError("expected a .onnx file, a .pt checkpoint or 'classical'", path)
    if not path.is_file():
        raise DataError("model file not found", path)
    if suffix == ".onnx":
        try:
            from skysense.inference import Segmenter
        except ImportError as exc:
            raise ModelFormatError(f"ONNX models are not available here ({exc})", path) from exc
        kwargs: dict[str, Any] = {"conf": conf, "iou": iou, "max_det": max_det}
        if imgsz:
            kwargs["imgsz"] = imgsz
        return Segmenter(path, **kwargs)
    try:
        from skysense.training.predict import TorchSegmenter
    except ImportError as exc:
        hint = ".pt checkpoints need the training extra (pip install skysense[train])"
        raise ModelFormatError(f"{hint}: {exc}", path) from exc
    kwargs = {"conf": conf, "iou": iou, "max_det": max_det}
    if imgsz:
        kwargs["imgsz"] = imgsz
    try:
        return TorchSegmenter(path, **kwargs)
    except ValueError as exc:  # e.g. an imgsz the network cannot take
        raise ConfigError(str(exc), path) from exc


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON beside the target, then rename it into place (a crash leaves the old file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(_jsonable(data), indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _jsonable(v: Any) -> Any:
    """Plain JSON types; NaN and infinities become null."""
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def format_table(metrics: dict[str, Any]) -> str:
    """The summary table the command prints (masks beside boxes, then pixels and counts)."""
    lines = [f"{'':30s} {'masks':>8s} {'boxes':>8s}"]
    for label, mk, bk in TABLE_ROWS:
        lines.append(f"{label:30s} {metrics[mk]:8.3f} {metrics[bk]:8.3f}")
    lines.append("")
    for key in ("pixel_precision", "pixel_recall", "pixel_iou", "pixel_f1"):
        lines.append(f"{key:30s} {metrics[key]:8.3f}")
    lines.append(f"{'images / instances / predictions':30s} {metrics['images']} / "
                 f"{metrics['instances']} / {metrics['predictions']}")
    lines.append(f"{'ms per image':30s} {metrics['ms_per_image']:8.1f}")
    per_class = metrics.get("per_class") or {}
    if len(per_class) > 1:
        lines.append("")
        lines.append(f"{'class':20s} {'inst':>6s} {'P':>6s} {'R':>6s} {'mAP50':>6s} {'50-95':>6s}")
        for name, row in per_class.items():
            lines.append(f"{name[:20]:20s} {row['instances']:6d} {row['precision']:6.3f} "
                         f"{row['recall']:6.3f} {row['mAP50']:6.3f} {row['mAP50_95']:6.3f}")
    return "\n".join(lines)


def evaluate_dataset(predictor: Any, dataset: Any, names: dict[int, str], pixel_conf: float,
                     max_det: int, show_progress: bool = True,
                     by_size: bool = False) -> dict[str, Any]:
    """Run ``predictor`` over ``dataset`` (Samples) into one evaluator; adds ``ms_per_image``
    and, with ``by_size``, ``by_size`` (mask AP per COCO area range, pycocotools)."""
    from skysense.commands._common import progress
    from skysense.metrics import SegmentationEvaluator, SizeBreakdown

    ev = SegmentationEvaluator(names, max_det=max_det, pixel_conf=pixel_conf)
    sizes = SizeBreakdown(max_det) if by_size else None
    total = len(dataset) if hasattr(dataset, "__len__") else None
    spent = 0.0
    items = progress(dataset, total=total, desc="eval", unit="img") if show_progress else dataset
    for sample in items:
        t0 = time.perf_counter()
        pred = predictor(sample.image)
        spent += time.perf_counter() - t0
        ev.process(sample, pred)
        if sizes is not None:
            sizes.process(sample, pred)
    metrics = ev.evaluate()
    metrics["ms_per_image"] = 1e3 * spent / max(metrics["images"], 1)
    if sizes is not None:
        metrics["by_size"] = sizes.evaluate()
    return metrics


@click.command("eval")
@click.option("--model", required=True,
              help="A .onnx model, a .pt checkpoint, or 'classical' (the non-learned baseline).")
@click.option("--data", required=True, type=click.Path(),
              help="Dataset folder or dataset yaml (MLAD-C layout, or images/ + masks/ pairs).")
@click.option("--split", default="val", show_default=True,
              type=click.Choice(["train", "val", "all"]))
@click.option("--json", "json_path", type=click.Path(dir_okay=False),
              help="Write the metrics to this JSON file (atomically).")
@click.option("--conf", default=0.001, show_default=True,
              help="Confidence threshold of the predictor (Ultralytics validates at 0.001).")
@click.option("--iou", default=0.7, show_default=True, help="NMS IoU threshold.")
@click.option("--imgsz", type=int, default=None,
              help="Network input size (default: the model's own).")
@click.option("--max-det", default=300, show_default=True, help="Detections kept per image.")
@click.option("--pixel-conf", default=0.25, show_default=True,
              help="Score an instance needs to count in the pixel metrics' union mask.")
@click.option("--by-size", is_flag=True,
              help="Also mask AP per COCO area range (small < 32² px, medium, large > 96² px), "
                   "by pycocotools.")
def eval_cmd(model: str, data: str, split: str, json_path: str | None, conf: float, iou: float,
             imgsz: int | None, max_det: int, pixel_conf: float, by_size: bool) -> None:
    """Evaluate a segmenter on a labelled dataset split.

    Instance metrics are Ultralytics' (yolo val): precision and recall at the confidence of
    maximum F1, mAP50 and mAP50-95 of masks and boxes; pixel precision, recall, IoU and F1 of
    the union cloud mask are pooled over the split.

    \b
    Examples:
      skysense eval --model runs/train/best.pt --data synth --json val.json
      skysense eval --model model.onnx --data MLAD-C/augmented_mladc/mladc.yaml
      skysense eval --model classical --data synth --split val
      skysense eval --model model.onnx --data synth --by-size
    """
    from skysense.datasets import open_dataset

    if not 0.0 <= conf < 1.0 or not 0.0 < iou <= 1.0 or not 0.0 <= pixel_conf <= 1.0:
        raise click.BadParameter("--conf and --pixel-conf must be in [0, 1), --iou in (0, 1]")
    dataset = open_dataset(data, split)
    if len(dataset) == 0:
        raise DataError(f"the {split!r} split has no images", data)
    names = dict(enumerate(getattr(dataset, "names", None) or []))
    predictor = build_predictor(model, conf, iou, imgsz, max_det)
    try:
        metrics = evaluate_dataset(predictor, dataset, names, pixel_conf, max_det,
                                   by_size=by_size)
    except OSError as exc:
        raise DataError(f"cannot read the dataset: {exc}", data) from exc
    metrics = {**metrics, "model": model, "data": str(data), "split": split, "conf": conf,
               "iou": iou, "max_det": max_det, "pixel_conf": pixel_conf}
    click.echo(format_table(metrics))
    if by_size:
        from skysense.metrics.by_size import format_sizes

        click.echo("")
        click.echo(format_sizes(metrics["by_size"]))
    if json_path:
        write_json_atomic(Path(json_path), metrics)
        click.echo(f"wrote {json_path}", err=True)
