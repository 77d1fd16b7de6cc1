"""Static int8 quantisation of an exported model, for on-board CPUs (onnxruntime.quantization).

The float export stays the reference. Its convolutions become int8 QDQ pairs calibrated on real
images letterboxed as the runtime does (per-channel weights, per-tensor uint8 activations);
every other op (the head's DFL decode, sigmoid scores, the prototype output) stays float32, so
the file keeps Ultralytics' two outputs and the metadata, and any YOLOv8-seg runtime reads it.
On the 2-core AMX Xeon this halves the time per 640x640 inference of the lite0 model.

Accuracy is checked, not assumed: ``quantize_int8`` refuses the file unless the int8 cloud
masks overlap the float model's on the calibration images (pixel IoU, ``min_iou``).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skysense.core.errors import ModelFormatError
from skysense.formats.model import INPUT_NAME


@dataclass(frozen=True)
class QuantizeResult:
    """What ``quantize_int8`` wrote and how close it stays to the float model."""

    path: Path
    calib_images: int
    mask_iou: float
    bytes: int


class _Reader:
    """onnxruntime's CalibrationDataReader protocol over a list of (C, H, W) tensors."""

    def __init__(self, tensors: list[np.ndarray], name: str) -> None:
        self._it = iter(tensors)
        self._name = name

    def get_next(self) -> dict[str, np.ndarray] | None:
        x = next(self._it, None)
        return None if x is None else {self._name: x[None]}

    def rewind(self) -> None:  # pragma: no cover - part of the protocol, unused here
        raise NotImplementedError


def _pooled_iou(a: list[np.ndarray], b: list[np.ndarray]) -> float:
    inter = sum(int(np.logical_and(x, y).sum()) for x, y in zip(a, b, strict=True))
    union = sum(int(np.logical_or(x, y).sum()) for x, y in zip(a, b, strict=True))
    return 1.0 if union == 0 else inter / union


def quantize_int8(
    model: str | os.PathLike,
    out: str | os.PathLike,
    images: list[np.ndarray],
    check_images: list[np.ndarray] | None = None,
    min_iou: float = 0.9,
) -> QuantizeResult:
    """Write an int8 copy of a float skysense/Ultralytics export, calibrated on ``images``.

    Args:
        model: the float ``.onnx`` (its metadata is copied, plus ``quantization: int8-qdq``).
        out: the file to write (replaced only when the check passes).
        images: BGR (or gray) uint8 images of the kind the model will see, at least 4.
        check_images: images for the fidelity check (default ``images``); other images than
            the calibration ones make it a fair check.
        min_iou: the pooled pixel IoU of int8 against float cloud masks on ``check_images``.

    Raises:
        ModelFormatError: too few images, or the int8 masks stray from the float ones.
    """
    import onnx
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    # the runtime's Segmenter is the judge of the int8 file (as the float parity check uses
    # the runtime's image reader); issue 13 moves the shared pieces below both layers
    from skysense.inference.segmenter import Segmenter

    src, out = Path(model), Path(out)
    if len(images) < 4:
        raise ModelFormatError(f"int8 calibration needs at least 4 images, got {len(images)}", src)
    ref = Segmenter(src, threads=1)
    # the runtime's own letterbox and scaling, so calibration sees what inference will see
    tensors = [ref.preprocess(img)[0].astype(np.float32) for img in images]
    check = images if check_images is None else check_images
    float_masks = [ref(img).cloud_mask for img in check]
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".quant-") as tmp:
        pre, q = Path(tmp) / "pre.onnx", Path(tmp) / "q.onnx"
        # symbolic shape inference cannot follow the head's decode; ONNX's own inference can
        quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
        quantize_static(
            str(pre), str(q), _Reader(tensors, INPUT_NAME),
            quant_format=QuantFormat.QDQ, op_types_to_quantize=["Conv"], per_channel=True,
            activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
            calibrate_method=CalibrationMethod.MinMax,
        )
        proto = onnx.load(str(q))
        float_proto = onnx.load(str(src), load_external_data=False)
        meta = {p.key: p.value for p in float_proto.metadata_props}
        meta["quantization"] = "int8-qdq"
        del proto.metadata_props[:]
        for k, v in meta.items():
            proto.metadata_props.add(key=k, value=v)
        onnx.save(proto, str(q))
        int8 = Segmenter(q, conf=ref.conf, threads=1)
        iou = _pooled_iou(float_masks, [int8(img).cloud_mask for img in check])
        if iou < min_iou:
            raise ModelFormatError(
                f"int8 cloud masks overlap the float ones by pixel IoU {iou:.3f} < {min_iou}", src
            )
        os.replace(q, out)
    return QuantizeResult(out, len(images), iou, out.stat().st_size)


def dataset_images(data: str | os.PathLike, split: str, n: int) -> list[np.ndarray]:
    """The first ``n`` images of a dataset split (any layout skysense reads)."""
    from skysense.datasets import open_dataset

    ds = open_dataset(data, split)
    return [ds[i].image for i in range(min(n, len(ds)))]
