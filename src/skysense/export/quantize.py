"""Static int8 quantisation of an exported model, for on-board CPUs (onnxruntime.quantization).

The float export stays the reference. Its convolutions become int8 QDQ pairs calibrated on real
images letterboxed as the runtime does (per-channel weights, per-tensor uint8 activations);
every other op (the head's DFL decode, sigmoid scores, the prototype output) stays float32, so
the file keeps Ultralytics' two outputs and the metadata, and any YOLOv8-seg runtime reads it.
Whether it is faster depends on the CPU: on this project's 2-core Xeon the lite0 model's int8
file (input block in float) takes 74 ms per 640x640 inference against 72 ms in float
(benchmarks/RESULTS.md), so the shipped model stays float.

Accuracy is checked, not assumed: ``quantize_int8`` refuses the file unless the int8 cloud
masks overlap the float model's on the check images (pixel IoU, ``min_iou``). Some layers
lose more to int8 rounding than others, so it tries a ladder of scopes, fastest first
(``SCOPES``: every convolution; all but the input block's, the stem and first block that see
the image itself; those and the head's too) and keeps the first that passes; a graph without
skysense's module names (an Ultralytics export) has no third rung.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skysense.core.errors import ModelFormatError
from skysense.core.files import write_bytes_atomic
from skysense.formats.model import (
    DEFAULT_CONF,
    INPUT_NAME,
    OUTPUT_DETECTIONS,
    OUTPUT_PROTOS,
    Letterbox,
    input_hw,
    parse_metadata,
)
from skysense.formats.onnx_session import open_session
from skysense.formats.segmentation import Segmentation

_DEFAULT_IMGSZ = 640

#: convolutions next to the input kept in float32 by the later rungs: the stem and the first
#: block see the image itself, and on the lite0 model their int8 rounding alone cost the masks
#: 0.12 of pixel IoU (0.85 -> 0.97 kept float)
INPUT_CONVS = 3
#: the ladder, tried in order; each rung keeps more in float32 (``_excluded``)
SCOPES = ("all convolutions", "all but the input block", "all but the input block and the head")


@dataclass(frozen=True)
class QuantizeResult:
    """What ``quantize_int8`` wrote and how close it stays to the float model."""

    path: Path
    calib_images: int
    mask_iou: float
    bytes: int
    scope: str = SCOPES[0]
    #: pixel IoU of every rung tried, in order (the last one is the one written)
    tried: tuple[tuple[str, float], ...] = ()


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


class _Judge:
    """An ONNX file on onnxruntime, its outputs decoded as training validates them.

    The pre- and post-processing are training's (``prepare_image``, ``non_max_suppression``,
    ``to_segmentation``), the runtime's rules in torch, so export never imports the runtime.
    The thresholds are the runtime's defaults: the file's ``conf`` (else 0.25), NMS IoU 0.7,
    at most 300 instances.
    """

    def __init__(self, path: Path, conf: float | None = None) -> None:
        self.path = path
        if not path.is_file():
            raise ModelFormatError("model file not found", path)
        try:
            self._sess = open_session(path, threads=1)  # telemetry off
        except Exception as exc:  # onnxruntime raises pybind types (InvalidProtobuf, Fail, ...)
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ModelFormatError(f"not a loadable ONNX model: {first[:200]}", path) from None
        try:
            md = parse_metadata(self._sess.get_modelmeta().custom_metadata_map)
        except ValueError as exc:  # a present but broken ``conf``
            raise ModelFormatError(str(exc), path) from None
        self.conf = conf if conf is not None else md.conf if md.conf is not None else DEFAULT_CONF
        self.end2end = bool(md.end2end)
        inp = self._sess.get_inputs()[0]
        self._input = inp.name
        self._dtype = np.float16 if inp.type == "tensor(float16)" else np.float32
        n, c, h, w = (d if isinstance(d, int) and d > 0 else None for d in inp.shape)
        self._batch = n or 1
        self.channels = c or md.channels or 3
        self.input_shape = (h, w) if h and w else input_hw(md.imgsz or _DEFAULT_IMGSZ)

    def preprocess(self, image: np.ndarray) -> tuple[np.ndarray, Letterbox]:
        """One image -> its (C, H, W) float32 network input (RGB or gray, /255), letterbox."""
        from skysense.training.data import prepare_image

        chw, box = prepare_image(image, self.input_shape, self.channels)
        return chw.astype(np.float32) / np.float32(255), box

    def __call__(self, image: np.ndarray) -> Segmentation:
        import torch

        from skysense.training.postprocess import non_max_suppression, to_segmentation
        from skysense.training.predict import check_finite

        x, box = self.preprocess(image)
        xb = np.repeat(x[None].astype(self._dtype), self._batch, axis=0)
        o0, o1 = (np.asarray(o, np.float32)[:1] for o in
                  self._sess.run([OUTPUT_DETECTIONS, OUTPUT_PROTOS], {self._input: xb}))
        det, protos = torch.from_numpy(o0), torch.from_numpy(o1)
        check_finite(det, protos, self.path)
        nc = det.shape[1] - 4 - protos.shape[1]
        if self.end2end:  # final rows [x1, y1, x2, y2, score, class, coeffs...]
            rows = det[0][det[0][:, 4] > self.conf][:300]
        else:
            rows = non_max_suppression(det, nc, self.conf, 0.7, 300)[0]
        return to_segmentation(rows, protos[0], box, nc)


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

    The first rung of ``SCOPES`` whose masks pass ``min_iou`` is written.

    Args:
        model: the float ``.onnx`` (its metadata is copied, plus ``quantization: int8-qdq``).
        out: the file to write (replaced only when the check passes).
        images: BGR (or gray) uint8 images of the kind the model will see, at least 4.
        check_images: images for the fidelity check (default ``images``); other images than
            the calibration ones make it a fair check.
        min_iou: the pooled pixel IoU of int8 against float cloud masks on ``check_images``.

    Raises:
        ModelFormatError: too few images, or the int8 masks of every rung stray from the
            float ones.
    """
    import onnx
    from onnxruntime.quantization.shape_inference import quant_pre_process

    src, out = Path(model), Path(out)
    if len(images) < 4:
        raise ModelFormatError(f"int8 calibration needs at least 4 images, got {len(images)}", src)
    ref = _Judge(src)
    # the runtime's letterbox and scaling, so calibration sees what inference will see
    tensors = [ref.preprocess(img)[0] for img in images]
    check = images if check_images is None else check_images
    float_masks = [ref(img).cloud_mask for img in check]
    out.parent.mkdir(parents=True, exist_ok=True)
    float_proto = onnx.load(str(src), load_external_data=False)
    meta = {p.key: p.value for p in float_proto.metadata_props} | {"quantization": "int8-qdq"}
    tried: list[tuple[str, float]] = []
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".quant-") as tmp:
        pre = Path(tmp) / "pre.onnx"
        # symbolic shape inference cannot follow the head's decode; ONNX's own inference can
        quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
        convs = [n.name for n in onnx.load(str(pre)).graph.node if n.op_type == "Conv"]
        seen: set[frozenset[str]] = set()
        for i, scope in enumerate(SCOPES):
            excluded = _excluded(scope, convs)
            if excluded in seen or len(excluded) == len(convs):
                continue  # no new rung in this graph (no head by skysense's name)
            seen.add(excluded)
            q = Path(tmp) / f"q{i}.onnx"
            _quantize(pre, q, tensors, sorted(excluded), meta)
            mask_iou = _pooled_iou(float_masks,
                                   [_Judge(q, conf=ref.conf)(img).cloud_mask for img in check])
            tried.append((scope, mask_iou))
            if mask_iou >= min_iou:
                write_bytes_atomic(out, q.read_bytes())
                return QuantizeResult(out, len(images), mask_iou, out.stat().st_size, scope,
                                      tuple(tried))
    runs = ", ".join(f"{name} {v:.3f}" for name, v in tried)
    raise ModelFormatError(
        f"int8 cloud masks overlap the float ones by pixel IoU < {min_iou} ({runs})", src
    )


def _excluded(scope: str, convs: list[str]) -> frozenset[str]:
    """The convolutions (graph order, input first) a rung of ``SCOPES`` keeps in float32."""
    keep: set[str] = set()
    if scope != SCOPES[0]:
        keep |= set(convs[:INPUT_CONVS])
    if scope == SCOPES[2]:
        keep |= {n for n in convs if n.startswith("/head/")}  # skysense's module name
    return frozenset(keep)


def _quantize(pre: Path, q: Path, tensors: list[np.ndarray], excluded: list[str],
              meta: dict[str, str]) -> None:
    """One QDQ quantisation of ``pre`` into ``q``, ``excluded`` convolutions left in float."""
    import onnx
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static

    quantize_static(
        str(pre), str(q), _Reader(tensors, INPUT_NAME),
        quant_format=QuantFormat.QDQ, op_types_to_quantize=["Conv"], per_channel=True,
        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
        calibrate_method=CalibrationMethod.MinMax, nodes_to_exclude=excluded,
    )
    proto = onnx.load(str(q))
    del proto.metadata_props[:]
    for k, v in meta.items():
        proto.metadata_props.add(key=k, value=v)
    onnx.save(proto, str(q))


def dataset_images(data: str | os.PathLike, split: str, n: int) -> list[np.ndarray]:
    """The first ``n`` images of a dataset split (any layout skysense reads)."""
    from skysense.datasets import open_dataset

    ds = open_dataset(data, split)
    return [ds[i].image for i in range(min(n, len(ds)))]
