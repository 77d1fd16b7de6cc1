"""PyTorch checkpoint -> ONNX in Ultralytics' YOLOv8-seg layout, with metadata and a parity proof.

The file is written aside (``core.files.aside_path``), checked against the checkpoint's model with
onnxruntime (:mod:`skysense.export.parity`), and only then moved into place, so a failed export
never replaces a good file. Layout, names and metadata follow ``skysense.formats.model``
(reference/yolov8-seg-format.md sections 1.6 and 2): input ``images`` (N, C, H, W) float32 in
[0, 1]; ``output0`` (N, 4 + nc + 32, A); ``output1`` (N, 32, H/4, W/4).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skysense.core.errors import ConfigError, ModelFormatError
from skysense.core.files import write_via
from skysense.export.half_weights import HALF_RTOL, store_weights_fp16
from skysense.export.operating_point import export_conf
from skysense.export.parity import DEFAULT_TOLERANCE, RTOL, ParityReport, check_parity
from skysense.formats.model import (
    CONF_KEY,
    INPUT_NAME,
    OUTPUT_DETECTIONS,
    OUTPUT_PROTOS,
    format_metadata,
    input_hw,
    letterbox,
)

DEFAULT_OPSET = 17
#: onnxruntime builds on embedded images lag behind; Ultralytics clamps the IR version to 10 too.
MAX_IR_VERSION = 10


@dataclass
class ExportResult:
    """What an export produced.

    Attributes:
        path: the ONNX file (in place, parity passed).
        parity: the parity report.
        metadata: the metadata props written (strings).
        imgsz: (height, width) of the export input.
        conf: the operating threshold written as ``conf``, or None (none written).
        conf_source: ``"argument"``, ``"checkpoint"`` (its validation max-F1 confidence) or
            ``"none"``.
    """

    path: Path
    parity: ParityReport
    metadata: dict[str, str]
    imgsz: tuple[int, int]
    conf: float | None = None
    conf_source: str = "none"


def build_metadata(ckpt: dict[str, Any], cfg: Any, imgsz: tuple[int, int], batch: int,
                   args: dict[str, Any], conf: float | None = None) -> dict[str, str]:
    """Metadata props: Ultralytics' keys (section 2.2 of the reference), then skysense's
    (``conf`` only when there is one: the runtime reads a missing one as 0.25)."""
    from skysense import __version__
    from skysense.core.config import to_plain

    names = ckpt.get("names") or [str(i) for i in range(cfg.nc)]
    names = dict(enumerate(names)) if isinstance(names, list | tuple) else dict(names)
    metrics = {k: v for k, v in dict(ckpt.get("metrics") or {}).items()
               if isinstance(v, int | float)}
    values: dict[str, Any] = {
        "description": f"skysense cloud segmenter ({cfg.arch}, {cfg.encoder}, YOLOv8-seg head)",
        "author": "skysense",
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(),
        "version": __version__,
        "license": "MIT",
        "docs": "DESIGN.md, Models",
        "stride": 32,
        "task": "segment",
        "head": "Segment",
        "batch": batch,
        "imgsz": list(imgsz),
        "names": names,
        "args": args,
        "channels": int(cfg.in_channels),
        "end2end": False,
        **({CONF_KEY: float(conf)} if conf is not None else {}),
        "skysense_version": __version__,
        "skysense_model_config": json.dumps(to_plain(cfg)),
        "skysense_train_config": json.dumps(ckpt.get("train_config") or {}),
        "skysense_metrics": json.dumps(metrics),
    }
    return format_metadata(values)


def _parse_imgsz(imgsz: int | tuple[int, int] | None, ckpt: dict[str, Any]) -> tuple[int, int]:
    size = imgsz if imgsz is not None else ckpt.get("imgsz") or 320
    try:
        return input_hw(size)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc


def parity_inputs(channels: int, imgsz: tuple[int, int], real_images: list[Path] | None,
                  rng: np.random.Generator, n_random: int = 2) -> dict[str, list[np.ndarray]]:
    """Inputs for the parity check: uniform noise, and images letterboxed as the runtime does.

    ``real_images`` are files; without them, toy cloud images from skysense.datasets stand in
    (labelled ``toy``), so the check always sees image-like inputs with structure and padding.
    """
    from skysense.formats.images import read_image  # the one image reader

    batches: dict[str, list[np.ndarray]] = {
        "random": [rng.random((channels, *imgsz), dtype=np.float32) for _ in range(n_random)]}
    images: list[np.ndarray] = []
    kind = "real"
    for p in real_images or []:
        images.append(read_image(p))
    if not images:
        from skysense.datasets.toy import make_toy_sample

        kind = "toy"
        images = [make_toy_sample(rng, size=(imgsz[1] + 37, imgsz[0] - 11), channels=channels)[0]
                  for _ in range(2)]
    tensors = []
    for img in images:
        if channels == 3 and img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        if channels == 1 and img.ndim == 3:
            import cv2

            img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2GRAY)
        boxed, _ = letterbox(img[..., :3] if img.ndim == 3 else img, imgsz)
        if channels == 3:
            boxed = boxed[..., ::-1]
        tensors.append(np.ascontiguousarray(boxed.transpose(2, 0, 1)).astype(np.float32) / 255)
    batches[kind] = tensors
    return batches


def default_real_images(ckpt: dict[str, Any], limit: int = 2) -> list[Path]:
    """A few validation images of the checkpoint's training data, where that folder exists."""
    data = (ckpt.get("train_config") or {}).get("data")
    if not data:
        return []
    root = Path(data)
    root = root.parent if root.is_file() else root
    for sub in ("val/images", "images/val", "images"):
        d = root / sub
        if d.is_dir():
            files = sorted(p for p in d.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            return files[:limit]
    return []


def _torch_export(model: Any, path: Path, channels: int, imgsz: tuple[int, int], batch: int,
                  opset: int, dynamic: bool) -> None:
    import torch

    dummy = torch.zeros(batch, channels, *imgsz)
    axes = None
    if dynamic:
        axes = {INPUT_NAME: {0: "batch", 2: "height", 3: "width"},
                OUTPUT_DETECTIONS: {0: "batch", 2: "anchors"},
                OUTPUT_PROTOS: {0: "batch", 2: "mask_height", 3: "mask_width"}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
        torch.onnx.export(model, dummy, str(path), input_names=[INPUT_NAME],
                          output_names=[OUTPUT_DETECTIONS, OUTPUT_PROTOS], opset_version=opset,
                          dynamic_axes=axes, do_constant_folding=True, dynamo=False)


def export_onnx(weights: str | os.PathLike, out: str | os.PathLike,
                imgsz: int | tuple[int, int] | None = None, opset: int = DEFAULT_OPSET,
                dynamic: bool = False, simplify: bool = False, batch: int = 1,
                real_images: list[Path] | None = None, tolerance: float = DEFAULT_TOLERANCE,
                seed: int = 0, half_weights: bool = False,
                conf: float | None = None) -> ExportResult:
    """Export a skysense checkpoint to ONNX and prove parity.

    Args:
        weights: a skysense ``.pt`` checkpoint (EMA weights are exported when present).
        out: the ``.onnx`` file to write.
        imgsz: export input size (int or (h, w)); default the checkpoint's training size.
        opset: ONNX opset (17 by default).
        dynamic: dynamic batch, height and width axes.
        simplify: run onnxslim on the graph.
        batch: static batch size (ignored when ``dynamic``).
        real_images: image files for the parity check (default: the training data's val
            images, else toy images).
        tolerance: max allowed |onnx - torch| per output part.
        seed: seeds the random parity inputs.
        half_weights: store the weights as float16 (half the file; compute stays float32;
            the parity bound's relative part becomes ``HALF_RTOL``).
        conf: the operating threshold to write as ``conf``; default the checkpoint's
            validation confidence of maximum mask F1 (none written when it has none).

    Raises:
        ModelFormatError: the checkpoint is unusable, or the export fails its parity check.
        ConfigError: a bad ``imgsz`` or ``conf``.
    """
    from skysense.core.optional import require

    onnx = require("onnx", "ONNX export")
    from skysense.training.checkpoint import load_checkpoint, load_model

    out = Path(out)
    try:
        ckpt = load_checkpoint(weights)
        model = load_model(weights)
    except ModelFormatError as exc:  # keep it to one line (torch's messages span several)
        first = exc.message.strip().splitlines()[0] if exc.message.strip() else "unreadable"
        raise ModelFormatError(first[:300], exc.path) from None
    model.export = True
    cfg = model.cfg
    hw = _parse_imgsz(imgsz, ckpt)
    batch = 1 if dynamic else int(batch)
    args = {"batch": batch, "dynamic": bool(dynamic), "opset": int(opset),
            "simplify": bool(simplify), "nms": None, "imgsz": list(hw),
            "half_weights": bool(half_weights)}
    op_conf, conf_source = export_conf(ckpt, conf)
    metadata = build_metadata(ckpt, cfg, hw, batch, args, op_conf)

    reports: list[ParityReport] = []

    def write(tmp: Path) -> None:
        """Export into ``tmp`` and prove it; an exception leaves ``out`` as it was."""
        _torch_export(model, tmp, cfg.in_channels, hw, batch, opset, dynamic)
        proto = onnx.load(str(tmp))
        if simplify:
            onnxslim = require("onnxslim", "ONNX simplification")
            proto = onnxslim.slim(proto)
        if half_weights:
            proto = store_weights_fp16(proto)
        proto.ir_version = min(proto.ir_version, MAX_IR_VERSION)
        del proto.metadata_props[:]
        for k, v in metadata.items():
            proto.metadata_props.add(key=k, value=v)
        onnx.checker.check_model(proto)
        onnx.save(proto, str(tmp))
        rng = np.random.default_rng(seed)
        real = real_images if real_images is not None else default_real_images(ckpt)
        batches = parity_inputs(cfg.in_channels, hw, real, rng)
        if dynamic:  # a second, non-square size proves the dynamic axes
            batches["random"].append(rng.random((cfg.in_channels, hw[0] + 32, hw[1]),
                                                dtype=np.float32))
        report = check_parity(model, tmp, batches, cfg.nc, tolerance,
                              rtol=HALF_RTOL if half_weights else RTOL)
        if not report.ok:
            worst = max(report.max_abs, key=lambda k: report.max_abs[k] / report.bound(k))
            raise ModelFormatError(
                f"export failed its parity check: {worst} differ by {report.max_abs[worst]:.3g} "
                f"> bound {report.bound(worst):.3g} (onnxruntime vs PyTorch)", out)
        reports.append(report)

    write_via(out, write, ".onnx")
    report = reports[0]
    return ExportResult(out, report, metadata, hw, op_conf, conf_source)
