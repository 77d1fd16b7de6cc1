"""Validation during training: the EMA model segments the validation split and the metrics
evaluator scores it (the same evaluator ``skysense eval`` uses).

Each validation image is first shrunk to fit the network input (the letterbox's own resize,
so the network sees exactly the same pixels) and its ground-truth masks with it; masks are
then compared at that size instead of the original one. For a 640x480 image at imgsz 320 this
is 4x fewer pixels to assemble and match, which matters because an early model puts
``max_det`` large low-confidence masks on every image at conf 0.001. The figures are a proxy
for model selection; ``skysense eval`` scores at the original resolution.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from skysense.datasets.sample import Sample
from skysense.formats.segmentation import Segmentation
from skysense.metrics import SegmentationEvaluator
from skysense.training.data import ImgSize, fit_to_input
from skysense.training.predict import segment_batch


def validate(
    model: nn.Module,
    samples: Sequence[Sample],
    imgsz: ImgSize,
    names: dict[int, str],
    *,
    conf: float = 0.001,
    iou: float = 0.7,
    max_det: int = 300,
    batch: int = 8,
    device: torch.device | str = "cpu",
    keep: int = 0,
) -> tuple[dict[str, Any], SegmentationEvaluator, list[tuple[Sample, Segmentation]]]:
    """Segment every validation sample (fitted to the input size) and evaluate.

    Args:
        model: the (EMA) model; put in eval mode here and left so.
        samples: the validation split.
        imgsz: network input (side or (h, w)).
        names: class id -> name.
        conf: decoding confidence threshold (Ultralytics validates at conf 0.001).
        iou: NMS IoU threshold.
        max_det: detections kept per image.
        batch: images per forward pass.
        device: the model's device.
        keep: return the first ``keep`` samples with their predictions (for the plots).

    Returns:
        The evaluator's dict, the evaluator (for its curves) and the kept (sample, prediction)
        pairs.
    """
    model.eval()
    ev = SegmentationEvaluator(names, max_det=max_det)
    kept: list[tuple[Sample, Segmentation]] = []
    for start in range(0, len(samples), batch):
        chunk = [
            fit_to_input(samples[i], imgsz, scaleup=False)[0]
            for i in range(start, min(start + batch, len(samples)))
        ]
        preds = segment_batch(model, [s.image for s in chunk], imgsz, conf, iou, max_det, device)
        for s, p in zip(chunk, preds, strict=True):
            ev.process(s, p)
            if len(kept) < keep:
                kept.append((s, p))
    return ev.evaluate(), ev, kept
