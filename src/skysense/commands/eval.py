"""``skysense eval``: instance and pixel metrics of a segmenter on a labelled dataset split."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from skysense.commands._common import COUNT, FRACTION, FRACTION_OPEN, IMGSZ, IOU
from skysense.core.errors import DataError
from skysense.core.files import write_json_atomic
from skysense.metrics.evaluate import evaluate_dataset
from skysense.predictors import build_predictor

#: The rows of the printed table: (label, mask key, box key).
TABLE_ROWS = (
    ("precision", "precision", "box_precision"),
    ("recall", "recall", "box_recall"),
    ("mAP50", "mAP50", "box_mAP50"),
    ("mAP50-95", "mAP50_95", "box_mAP50_95"),
    ("mAP50 (COCO integration)", "coco_mAP50", "box_coco_mAP50"),
    ("mAP50-95 (COCO integration)", "coco_mAP50_95", "box_coco_mAP50_95"),
)


def operating_conf_of(model: str, predictor: Any) -> tuple[float, str]:
    """The threshold the model runs at outside evaluation, and its source.

    An ONNX file's own ``conf`` (``"model"``), a checkpoint's validation confidence of maximum
    mask F1 (``"checkpoint"``, what its export would carry), else 0.25 (``"default"``).
    """
    from skysense.formats.model import DEFAULT_CONF, conf_from_metrics

    own = getattr(predictor, "model_conf", None)
    if own is not None:
        return float(own), "model"
    if model != "classical" and Path(model).suffix.lower() == ".pt":
        from skysense.training.checkpoint import load_checkpoint

        found = conf_from_metrics(dict(load_checkpoint(model).get("metrics") or {}))
        if found is not None:
            return found, "checkpoint"
    return DEFAULT_CONF, "default"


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
    lines += _operating_lines(metrics)
    per_class = metrics.get("per_class") or {}
    if len(per_class) > 1:
        lines.append("")
        lines.append(f"{'class':20s} {'inst':>6s} {'P':>6s} {'R':>6s} {'mAP50':>6s} {'50-95':>6s}")
        for name, row in per_class.items():
            lines.append(f"{name[:20]:20s} {row['instances']:6d} {row['precision']:6.3f} "
                         f"{row['recall']:6.3f} {row['mAP50']:6.3f} {row['mAP50_95']:6.3f}")
    return "\n".join(lines)


def _operating_lines(metrics: dict[str, Any]) -> list[str]:
    """What the precision / recall rows mean, and the figures at the model's own threshold."""
    if "conf_at_max_f1" not in metrics:
        return []
    lines = ["", f"precision / recall above: at conf {metrics['conf_at_max_f1']:.3g}, where the "
             "mask F1 peaks on this split (Ultralytics' definition)"]
    if "operating_conf" in metrics:
        origin = {"model": "the model's own", "checkpoint": "the checkpoint's max-F1 conf",
                  "default": "default; the model has no conf",
                  "argument": "given"}[metrics["operating_conf_source"]]
        lines.append(f"at the operating conf {metrics['operating_conf']:.3g} ({origin}): mask "
                     f"precision {metrics['operating_precision']:.3f}, recall "
                     f"{metrics['operating_recall']:.3f}, F1 {metrics['operating_f1']:.3f}")
    if "pixel_conf" in metrics:
        lines.append(f"pixel metrics: the union mask of instances above conf "
                     f"{metrics['pixel_conf']:.3g}")
    return lines


@click.command("eval")
@click.option("--model", required=True,
              help="A .onnx model, a .pt checkpoint, or 'classical' (the non-learned baseline).")
@click.option("--data", required=True, type=click.Path(),
              help="Dataset folder or dataset yaml (MLAD-C layout, or images/ + masks/ pairs).")
@click.option("--split", default="val", show_default=True,
              type=click.Choice(["train", "val", "all"]))
@click.option("--json", "json_path", type=click.Path(dir_okay=False),
              help="Write the metrics to this JSON file (atomically).")
@click.option("--conf", type=FRACTION_OPEN, default=0.001, show_default=True,
              help="Confidence threshold of the predictor (Ultralytics validates at 0.001); "
                   "mAP needs it low.")
@click.option("--operating-conf", type=FRACTION, default=None,
              help="Also report mask precision / recall at this threshold (default: the "
                   "model's own: an ONNX file's 'conf', a checkpoint's max-F1 conf, else 0.25).")
@click.option("--iou", type=IOU, default=0.7, show_default=True, help="NMS IoU threshold.")
@click.option("--imgsz", type=IMGSZ, default=None,
              help="Network input size (default: the model's own).")
@click.option("--max-det", type=COUNT, default=300, show_default=True,
              help="Detections kept per image.")
@click.option("--pixel-conf", type=FRACTION, default=None,
              help="Score an instance needs to count in the pixel metrics' union mask "
                   "(default: the operating conf, as the runtime's mask).")
@click.option("--by-size", is_flag=True,
              help="Also mask AP per COCO area range (small < 32² px, medium, large > 96² px), "
                   "by pycocotools.")
def eval_cmd(model: str, data: str, split: str, json_path: str | None, conf: float,
             operating_conf: float | None, iou: float, imgsz: int | None, max_det: int,
             pixel_conf: float | None, by_size: bool) -> None:
    """Evaluate a segmenter on a labelled dataset split.

    Instance metrics are Ultralytics' (yolo val): precision and recall at the confidence of
    maximum F1 on this split, mAP50 and mAP50-95 of masks and boxes, all from predictions down
    to --conf. Mask precision and recall are also reported at the model's operating threshold
    (what segment and run use); pixel precision, recall, IoU and F1 of the union cloud mask at
    that threshold are pooled over the split.

    \b
    Examples:
      skysense eval --model runs/train/best.pt --data synth --json val.json
      skysense eval --model model.onnx --data MLAD-C/augmented_mladc/mladc.yaml
      skysense eval --model classical --data synth --split val
      skysense eval --model model.onnx --data synth --by-size
      skysense eval --model model.onnx --data synth --operating-conf 0.4
    """
    from skysense.datasets import open_dataset

    dataset = open_dataset(data, split)
    if len(dataset) == 0:
        raise DataError(f"the {split!r} split has no images", data)
    names = dict(enumerate(getattr(dataset, "names", None) or []))
    predictor = build_predictor(model, conf, iou, imgsz, max_det)
    if operating_conf is not None:
        op_conf, op_source = operating_conf, "argument"
    else:
        op_conf, op_source = operating_conf_of(model, predictor)
    pixel_conf = op_conf if pixel_conf is None else pixel_conf
    try:
        metrics = evaluate_dataset(predictor, dataset, names, pixel_conf, max_det,
                                   by_size=by_size, operating_conf=op_conf)
    except OSError as exc:
        raise DataError(f"cannot read the dataset: {exc}", data) from exc
    metrics = {**metrics, "model": model, "data": str(data), "split": split, "conf": conf,
               "iou": iou, "max_det": max_det, "pixel_conf": pixel_conf,
               "operating_conf": op_conf, "operating_conf_source": op_source}
    click.echo(format_table(metrics))
    if by_size:
        from skysense.metrics.by_size import format_sizes

        click.echo("")
        click.echo(format_sizes(metrics["by_size"]))
    if json_path:
        write_json_atomic(Path(json_path), metrics)
        click.echo(f"wrote {json_path}", err=True)
