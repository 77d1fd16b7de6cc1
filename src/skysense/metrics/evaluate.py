"""Scoring a predictor over a labelled dataset with one evaluator (detectron2's pattern).

Any callable image -> Segmentation is a predictor (an ONNX ``Segmenter``, a torch checkpoint's,
the classical baseline), and any iterable of Samples a dataset, so ``eval``, the benchmarks
and training's validation score every model kind with the same code.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from skysense.core.progress import progress
from skysense.metrics.by_size import SizeBreakdown
from skysense.metrics.recall import OperatingRecall
from skysense.metrics.segmentation import SegmentationEvaluator


def at_conf(curves: dict[str, Any], conf: float) -> dict[str, float]:
    """Class-mean mask precision, recall and F1 (IoU 0.5) of the detections above ``conf``.

    Read from the evaluator's curves against confidence, as Ultralytics reads its max-F1
    figures, so at ``conf_at_max_f1`` these equal ``precision`` and ``recall``.
    """
    x = np.asarray(curves["x"], float)
    p = np.array([np.interp(conf, x, c) for c in curves["precision_conf"]])
    r = np.array([np.interp(conf, x, c) for c in curves["recall_conf"]])
    f1 = 2 * p * r / np.maximum(p + r, 1e-16)
    return {k: float(v.mean()) if v.size else 0.0
            for k, v in (("precision", p), ("recall", r), ("f1", f1))}


def evaluate_dataset(predictor: Any, dataset: Any, names: dict[int, str], pixel_conf: float,
                     max_det: int, show_progress: bool = True,
                     by_size: bool = False,
                     operating_conf: float | None = None) -> dict[str, Any]:
    """Run ``predictor`` over ``dataset`` (Samples) into one evaluator; adds ``ms_per_image``,
    with ``by_size`` ``by_size`` (mask AP per COCO area range, pycocotools), and with
    ``operating_conf`` ``operating_precision, operating_recall, operating_f1`` (:func:`at_conf`)
    and ``operating_recall_large`` (clouds of at least 32² px found at that conf, mask IoU 0.5).
    """

    ev = SegmentationEvaluator(names, max_det=max_det, pixel_conf=pixel_conf)
    sizes = SizeBreakdown(max_det) if by_size else None
    large = OperatingRecall(operating_conf) if operating_conf is not None else None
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
        if large is not None:
            large.process(sample, pred)
    metrics = ev.evaluate()
    metrics["ms_per_image"] = 1e3 * spent / max(metrics["images"], 1)
    if operating_conf is not None:
        at = at_conf(ev.curves("mask"), operating_conf)
        metrics.update({f"operating_{k}": v for k, v in at.items()})
        metrics["operating_recall_large"] = large.evaluate()["recall"]
    if sizes is not None:
        metrics["by_size"] = sizes.evaluate()
    return metrics
