"""The ONNX segmenter: any YOLOv8-seg ONNX file (ours or Ultralytics') -> instances, cloud mask.

The model describes itself through its metadata props (names, imgsz, channels, end2end; see
``skysense.formats.model``); what the metadata leaves open is read from the graph's input and
output shapes. The same code path serves raw heads (N, 4 + nc + 32, A), decoded here with numpy
NMS, and end-to-end heads (N, K, 6 + 32). torch is never imported.

Errors (all ``skysense.core.errors.SkysenseError``, one line each):
    ModelFormatError: the file is missing, not ONNX, truncated, not a segmentation model, its
        outputs do not have the YOLOv8-seg shapes, its metadata ``conf`` is not in (0, 1), or
        its input size needs buffers over ``SKYSENSE_MAX_BUFFER_MB`` (``core.limits``).
    ConfigError: a ``conf`` argument outside [0, 1].
    DataError: an image cannot be read or is not 8-bit.
    ShapeError: an image array has neither 2 dimensions nor 3 with 1, 3 or 4 channels.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from skysense.core.errors import ConfigError, DataError, ModelFormatError, ShapeError
from skysense.core.limits import check_buffer, check_pixels
from skysense.formats.images import image_size_from_header
from skysense.formats.model import (
    DEFAULT_CONF,
    INPUT_NAME,
    NUM_MASKS,
    OUTPUT_DETECTIONS,
    OUTPUT_PROTOS,
    Letterbox,
    ModelMetadata,
    check_conf,
    letterbox,
    parse_metadata,
    scale_boxes,
)
from skysense.formats.onnx_session import open_session
from skysense.formats.segmentation import Segmentation
from skysense.inference.decode import Detections, assemble_masks, decode_end2end, decode_raw

log = logging.getLogger(__name__)

ImageLike = np.ndarray | str | os.PathLike

_DEFAULT_IMGSZ = 640


def load_image(path: str | os.PathLike) -> np.ndarray:
    """Read an 8-bit image as OpenCV does (BGR, or 2-D for grayscale).

    Raises:
        DataError: the file is missing, not an image, not 8-bit, or over
            ``SKYSENSE_MAX_PIXELS`` (from its header, before decoding).
    """
    p = Path(path)
    if not p.is_file():
        raise DataError("image file not found", p)
    size = image_size_from_header(p)
    if size is not None:  # an unknown header is left to OpenCV, which refuses it below
        check_pixels(*size, p)
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError("cannot read image (not an image file, or truncated)", p)
    if img.dtype != np.uint8:
        raise DataError(f"expected an 8-bit image, got {img.dtype}", p)
    return img


def _check_arg_conf(conf: float) -> float:
    try:
        return check_conf(conf, "conf", closed=True)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def _static(dim: object) -> int | None:
    return dim if isinstance(dim, int) and dim > 0 else None


class Segmenter:
    """Segment images with a YOLOv8-seg ONNX model on onnxruntime.

    Args:
        model_path: the ``.onnx`` file.
        conf: keep instances scoring above this. None (the default): the model's own operating
            threshold (metadata ``conf``, written by ``skysense export``: the validation
            confidence of maximum mask F1), else 0.25 (Ultralytics' default) for a file
            without it. ``conf_source`` says which one is in use.
        iou: NMS IoU threshold (raw heads only; end-to-end heads are final).
        max_det: at most this many instances per image.
        threads: onnxruntime intra-op threads (None: onnxruntime's default, all cores).
        agnostic: one NMS over all classes instead of one per class.
        multi_label: one candidate per (anchor, class) above ``conf``, as Ultralytics validates.
        classes: keep only these class ids (None: all).
        imgsz: network input (height, width) or one int, for graphs with dynamic height/width;
            default: the metadata's ``imgsz``, else 640. Ignored for static graphs.
        providers: onnxruntime execution providers (default CPU).
        max_batch: images per run for graphs with a dynamic batch axis.

    Attributes:
        conf: the threshold in use.
        conf_source: where it came from: ``"argument"``, ``"model"`` (the file's ``conf``) or
            ``"default"`` (0.25, the file has none).
        model_conf: the file's own ``conf``, or None.

    Raises:
        ModelFormatError, ConfigError: see the module docstring.

    Examples:
        >>> seg = Segmenter("model.onnx")                       # doctest: +SKIP
        >>> seg.conf, seg.conf_source                           # doctest: +SKIP
        (0.243, 'model')
        >>> out = seg(cv2.imread("frame.png"))                  # doctest: +SKIP
        >>> strict = seg(cv2.imread("frame.png"), conf=0.5)     # doctest: +SKIP
    """

    def __init__(self, model_path: str | os.PathLike, conf: float | None = None, iou: float = 0.7,
                 max_det: int = 300, threads: int | None = None, agnostic: bool = False,
                 multi_label: bool = False, classes: Sequence[int] | None = None,
                 imgsz: int | tuple[int, int] | None = None,
                 providers: Sequence[str] | None = None, max_batch: int = 16) -> None:
        self.path = Path(model_path)
        self.iou, self.max_det = float(iou), int(max_det)
        self.agnostic, self.multi_label = bool(agnostic), bool(multi_label)
        self.classes = None if classes is None else tuple(int(c) for c in classes)
        self.max_batch = max(1, int(max_batch))
        self._session = self._open(threads, providers)
        try:
            self.metadata: ModelMetadata = parse_metadata(
                self._session.get_modelmeta().custom_metadata_map)
        except ValueError as exc:  # a present but broken ``conf``
            raise ModelFormatError(str(exc), self.path) from None
        self.model_conf = self.metadata.conf
        self.conf, self.conf_source = self._operating_conf(conf)
        self._inspect(imgsz)
        self._told: set[str] = set()

    # ------------------------------------------------------------------------------------------
    # loading

    def _operating_conf(self, conf: float | None) -> tuple[float, str]:
        """The threshold to use and where it came from (DESIGN.md, Models)."""
        if conf is not None:
            return _check_arg_conf(conf), "argument"
        if self.model_conf is not None:
            return self.model_conf, "model"
        return DEFAULT_CONF, "default"

    def _open(self, threads: int | None, providers: Sequence[str] | None):
        if not self.path.is_file():
            raise ModelFormatError("model file not found", self.path)
        if self.path.stat().st_size == 0:
            raise ModelFormatError("empty file, not an ONNX model", self.path)
        try:
            return open_session(self.path, threads, providers)  # telemetry off
        except Exception as exc:  # onnxruntime raises pybind types (InvalidProtobuf, Fail, ...)
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ModelFormatError(
                f"not a loadable ONNX model (truncated or not ONNX?): {first[:200]}", self.path
            ) from None

    def _inspect(self, imgsz: int | tuple[int, int] | None) -> None:
        """Find the input and the two outputs, and check they have YOLOv8-seg's shapes."""
        md = self.metadata
        if md.task is not None and md.task != "segment":
            raise ModelFormatError(f"task is {md.task!r}, a segmentation model is needed",
                                   self.path)
        inputs = self._session.get_inputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            shapes = [tuple(i.shape) for i in inputs]
            raise ModelFormatError(
                f"expected one (N, C, H, W) input named {INPUT_NAME!r}, got {shapes}", self.path)
        inp = inputs[0]
        self._input_name = inp.name
        self._input_dtype = np.float16 if inp.type == "tensor(float16)" else np.float32
        if inp.type not in ("tensor(float)", "tensor(float16)"):
            raise ModelFormatError(f"input {inp.name!r} is {inp.type}, expected float", self.path)
        n, c, h, w = (_static(d) for d in inp.shape)
        self.batch = n  # None = dynamic batch
        self.channels = c or md.channels or 3
        if self.channels not in (1, 3):
            raise ModelFormatError(f"input has {self.channels} channels, expected 1 or 3",
                                   self.path)
        if h and w:
            self.input_shape = (h, w)
            asked = (imgsz, imgsz) if isinstance(imgsz, int) else imgsz
            if asked is not None and tuple(asked) != (h, w):
                log.warning("%s has a static %dx%d input; ignoring imgsz=%s", self.path.name,
                            h, w, imgsz)
        else:
            size = imgsz if imgsz is not None else md.imgsz or _DEFAULT_IMGSZ
            self.input_shape = ((size, size) if isinstance(size, int)
                                else (int(size[0]), int(size[1])))
        self._check_input_budget(inp.name, bool(h and w))

        outs = self._session.get_outputs()
        det = self._pick(outs, OUTPUT_DETECTIONS, 3)
        pro = self._pick(outs, OUTPUT_PROTOS, 4)
        if det is None or pro is None:
            shapes = {o.name: tuple(o.shape) for o in outs}
            raise ModelFormatError(
                f"outputs {shapes} are not YOLOv8-seg's: expected {OUTPUT_DETECTIONS} "
                f"(N, 4+nc+32, A) or (N, K, 6+32) and {OUTPUT_PROTOS} (N, 32, H/4, W/4)", self.path)
        self._det_name, self._proto_name = det.name, pro.name
        self.num_masks = _static(pro.shape[1]) or NUM_MASKS
        self.names = dict(md.names)
        c0 = _static(det.shape[1])
        self.end2end = md.end2end
        if self.end2end is None and _static(det.shape[2]) == 6 + self.num_masks:
            self.end2end = not (self.names and c0 == 4 + len(self.names) + self.num_masks)
        if not self.end2end and c0 is not None:
            nc = c0 - 4 - self.num_masks
            if nc < 1 or (self.names and nc != len(self.names)):
                raise ModelFormatError(
                    f"{det.name} has {c0} channels: not 4 + nc + {self.num_masks} for "
                    f"{len(self.names) or 'any'} classes (a YOLOv8-seg raw head)", self.path)
            if not self.names:
                self.names = {i: str(i) for i in range(nc)}
        self.end2end = bool(self.end2end)

    def _check_input_budget(self, name: str, static: bool) -> None:
        """Refuse an input size whose buffers pass ``SKYSENSE_MAX_BUFFER_MB`` before any exists.

        Counted per input pixel and batch item: the input tensor (C x the float size), the
        letterboxed uint8 image (C) and the float32 mask prototypes at 1/4 resolution
        (32 x 4 / 16 = 8 bytes); a declared 1x3x65536x65536 input would need 92 GiB.
        """
        h, w = self.input_shape
        n = self.batch or 1
        itemsize = np.dtype(self._input_dtype).itemsize
        per_px = self.channels * itemsize + self.channels + NUM_MASKS * 4 // 16
        dtype = "float16" if itemsize == 2 else "float32"
        check_buffer(
            n * h * w * per_px,
            f"input {name!r} of {n}x{self.channels}x{h}x{w} {dtype} (with its letterboxed "
            "image and mask prototypes)",
            self.path,
            "export the model at a smaller imgsz" if static else "give a smaller imgsz",
            error=ModelFormatError,
        )

    @staticmethod
    def _pick(outs, name: str, rank: int):
        named = [o for o in outs if o.name == name and len(o.shape) == rank]
        if named:
            return named[0]
        ranked = [o for o in outs if len(o.shape) == rank]
        return ranked[0] if len(ranked) == 1 else None

    @property
    def conf_note(self) -> str:
        """The threshold in use and its origin, for a command's output."""
        origin = {"argument": "given", "model": "the model's own",
                  "default": "default; the model has no conf"}[self.conf_source]
        return f"conf {self.conf:.3g} ({origin})"

    @property
    def nc(self) -> int:
        """Number of classes (from the metadata names, else from the output shape)."""
        return len(self.names)

    # ------------------------------------------------------------------------------------------
    # running

    def __call__(self, image: ImageLike | Sequence[ImageLike],
                 conf: float | None = None) -> Segmentation | list[Segmentation]:
        """Segment one image (HxW or HxWxC uint8 BGR, or a path), or a list of them.

        ``conf`` overrides the threshold for this call only (None: ``self.conf``).
        """
        if isinstance(image, list | tuple):
            return self.predict_batch(image, conf)
        return self.predict_batch([image], conf)[0]

    def predict(self, image: ImageLike, conf: float | None = None) -> Segmentation:
        """Segment one image; see :meth:`__call__`."""
        return self.predict_batch([image], conf)[0]

    def predict_batch(self, images: Sequence[ImageLike],
                      conf: float | None = None) -> list[Segmentation]:
        """Segment several images in batches (static-batch graphs get zero-padded batches).

        Timing per result: its own ``preprocess`` and ``postprocess``; ``inference`` is the
        batch's run time divided by the images in it. ``conf``: as in :meth:`__call__`.
        """
        conf = self.conf if conf is None else _check_arg_conf(conf)
        results: list[Segmentation] = []
        step = self.batch or self.max_batch
        for s in range(0, len(images), step):
            results.extend(self._run_chunk(list(images[s:s + step]), conf))
        return results

    def _run_chunk(self, images: list[ImageLike], conf: float) -> list[Segmentation]:
        tensors, boxes, pre_ms = [], [], []
        for im in images:
            ti = time.perf_counter()
            x, lb = self.preprocess(im)
            tensors.append(x)
            boxes.append(lb)
            pre_ms.append((time.perf_counter() - ti) * 1e3)
        batch = np.stack(tensors)
        if self.batch and len(batch) < self.batch:
            batch = np.concatenate([batch, np.zeros((self.batch - len(batch), *batch.shape[1:]),
                                                    batch.dtype)])
        t1 = time.perf_counter()
        det_out, proto_out = self._session.run([self._det_name, self._proto_name],
                                               {self._input_name: batch})
        infer_ms = (time.perf_counter() - t1) * 1e3 / len(images)
        det_out = np.asarray(det_out, dtype=np.float32)
        proto_out = np.asarray(proto_out, dtype=np.float32)
        self._check_outputs(det_out, proto_out)
        out = []
        for i, lb in enumerate(boxes):
            tp = time.perf_counter()
            seg = self.postprocess(det_out[i], proto_out[i], lb, conf)
            seg.timing_ms = {"preprocess": pre_ms[i], "inference": infer_ms,
                             "postprocess": (time.perf_counter() - tp) * 1e3}
            seg.timing_ms["total"] = sum(seg.timing_ms.values())
            out.append(seg)
        return out

    def _check_outputs(self, det: np.ndarray, protos: np.ndarray) -> None:
        nm = self.num_masks
        h, w = self.input_shape
        ok_protos = protos.ndim == 4 and protos.shape[1] == nm
        if self.end2end:
            ok_det = det.ndim == 3 and det.shape[2] == 6 + nm
        else:
            ok_det = det.ndim == 3 and det.shape[1] == 4 + self.nc + nm
        if not (ok_det and ok_protos):
            raise ModelFormatError(
                f"model returned {OUTPUT_DETECTIONS} {det.shape} and {OUTPUT_PROTOS} "
                f"{protos.shape} for a {h}x{w} input: not YOLOv8-seg's layout", self.path)
        for name, out in ((OUTPUT_DETECTIONS, det), (OUTPUT_PROTOS, protos)):
            if not np.isfinite(out).all():  # NaN scores fail every threshold: "no clouds"
                raise ModelFormatError(
                    f"model returned NaN or infinite values in {name} "
                    f"({int((~np.isfinite(out)).sum())} of {out.size}): its weights are broken "
                    "(a diverged training?); refusing to report no clouds", self.path)

    def _as_image(self, image: ImageLike) -> np.ndarray:
        if isinstance(image, str | os.PathLike):
            image = load_image(image)
        if not isinstance(image, np.ndarray):
            raise DataError(f"expected an image array or path, got {type(image).__name__}")
        if image.dtype != np.uint8:
            raise DataError(f"expected a uint8 image, got {image.dtype}")
        if image.ndim >= 2 and min(image.shape[:2]) == 0:
            raise DataError(f"empty image of shape {image.shape}")
        if image.ndim == 3 and image.shape[2] == 1:
            image = image[..., 0]
        if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (3, 4))):
            raise ShapeError("image", image.shape, ["H", "W", "C in 1, 3, 4"])
        if image.ndim == 3 and image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
        if image.ndim == 2 and self.channels == 3:
            self._tell_once("gray2bgr", "%s expects 3-channel images; converting a grayscale image "
                            "to BGR by repeating it", self.path.name)
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        elif image.ndim == 3 and self.channels == 1:
            self._tell_once("bgr2gray", "%s expects 1-channel images; converting a colour image "
                            "to grayscale", self.path.name)
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        return image

    def _tell_once(self, key: str, msg: str, *args: object) -> None:
        if key not in self._told:
            self._told.add(key)
            log.warning(msg, *args)

    def preprocess(self, image: ImageLike) -> tuple[np.ndarray, Letterbox]:
        """One image -> the (C, H, W) network input (RGB or gray, /255) and its letterbox."""
        img = self._as_image(image)
        boxed, lb = letterbox(img, self.input_shape)
        if self.channels == 3:
            boxed = boxed[..., ::-1]  # BGR -> RGB
        x = np.ascontiguousarray(boxed.transpose(2, 0, 1)).astype(np.float32) / np.float32(255)
        return x.astype(self._input_dtype, copy=False), lb

    def decode(self, det: np.ndarray, conf: float | None = None) -> Detections:
        """One image's output0 rows -> detections in network-input pixels."""
        conf = self.conf if conf is None else conf
        if self.end2end:
            return decode_end2end(det, conf, self.max_det, self.classes)
        return decode_raw(det, self.nc, conf, self.iou, self.max_det, self.agnostic,
                          self.multi_label, self.classes)

    def postprocess(self, det: np.ndarray, protos: np.ndarray, lb: Letterbox,
                    conf: float | None = None) -> Segmentation:
        """One image's outputs -> instances in original-image pixels (empty masks dropped)."""
        d = self.decode(det, conf)
        boxes = scale_boxes(d.boxes, lb)
        masks = assemble_masks(protos, d.coeffs, boxes, lb)
        keep = masks.any(axis=(1, 2))
        return Segmentation(boxes[keep], d.scores[keep].astype(np.float32),
                            d.classes[keep].astype(np.int64), masks[keep])
