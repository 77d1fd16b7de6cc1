"""The ONNX model contract as code: tensor names, metadata keys, strides and the letterbox.

Both sides of the contract use this module: ``skysense.export`` writes files that follow it and
``skysense.inference`` reads any file that follows it (its own, or one from
``yolo export format=onnx``). It is torch-free on purpose; see DESIGN.md "Models" and
``reference/yolov8-seg-format.md`` (sections 1.6, 2, 2.1, 2.2, 3.4) for where each rule comes from.

Ultralytics' letterbox and box mapping are re-implemented here (they are a few lines of
arithmetic, and Ultralytics is AGPL and torch-bound), with its exact rounding, because a
half-pixel difference in the padding shifts masks visibly at proto resolution (pitfall 3).
"""

from __future__ import annotations

import ast
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

#: Name of the input tensor (N, C, H, W), float RGB (or gray) in [0, 1].
INPUT_NAME = "images"
#: Detections: (N, 4 + nc + 32, A) raw, or (N, K, 6 + 32) end-to-end.
OUTPUT_DETECTIONS = "output0"
#: Mask prototypes: (N, 32, H/4, W/4).
OUTPUT_PROTOS = "output1"
#: Feature strides of the three head levels (P3, P4, P5).
STRIDES: tuple[int, ...] = (8, 16, 32)
#: Number of mask coefficients / prototypes.
NUM_MASKS = 32
#: DFL bins per box side.
REG_MAX = 16
#: Prototype resolution is the input's divided by this.
PROTO_DOWNSAMPLE = 4
#: Letterbox padding value, all channels (Ultralytics' LetterBox default).
PAD_VALUE = 114
#: Offset class-aware NMS adds per class id (Ultralytics' max_wh), in input pixels.
CLASS_OFFSET_PX = 7680.0

#: Metadata keys Ultralytics writes (reference section 2.2), in its order.
ULTRALYTICS_KEYS: tuple[str, ...] = (
    "description", "author", "date", "version", "license", "docs", "stride", "task", "head",
    "batch", "imgsz", "names", "args", "channels", "end2end",
)
#: skysense's own keys (values are JSON strings, except ``channels`` which Ultralytics shares,
#: and ``conf``, a plain number).
SKYSENSE_KEYS: tuple[str, ...] = ("conf", "skysense_version", "skysense_model_config",
                                  "skysense_train_config", "skysense_metrics")
#: The metadata key of the model's operating threshold (DESIGN.md, Models).
CONF_KEY = "conf"
#: The threshold for a file without ``conf`` (an Ultralytics export): Ultralytics' predict
#: default (reference section 3.1).
DEFAULT_CONF = 0.25
#: The metric the operating threshold is taken from: the confidence where the smoothed
#: class-mean *mask* F1 peaks on the validation split (``skysense.metrics``), because the
#: runtime's product is the mask; the box one is ``box_conf_at_max_f1``.
CONF_METRIC = "conf_at_max_f1"


def input_hw(imgsz: int | tuple[int, int] | list[int]) -> tuple[int, int]:
    """A network input size as (height, width): one int is a square, a pair is (h, w) as in
    Ultralytics' ``imgsz=[h, w]``. Raises ValueError unless both are positive multiples of 32
    (the largest stride)."""
    if isinstance(imgsz, int | float):
        hw = (int(imgsz), int(imgsz))
    elif isinstance(imgsz, list | tuple) and len(imgsz) == 2:
        hw = (int(imgsz[0]), int(imgsz[1]))
    else:
        raise ValueError(f"imgsz must be an int or [height, width], got {imgsz!r}")
    if min(hw) < 32 or hw[0] % 32 or hw[1] % 32:
        raise ValueError(f"imgsz must be positive multiples of 32, got {imgsz!r}")
    return hw


def anchor_count(height: int, width: int, strides: tuple[int, ...] = STRIDES) -> int:
    """Anchors of a raw head for an input of this size (640x640 -> 8400).

    Raises:
        ValueError: the size is not a multiple of the largest stride.
    """
    if height % max(strides) or width % max(strides):
        raise ValueError(f"input {height}x{width} is not a multiple of {max(strides)}")
    return sum((height // s) * (width // s) for s in strides)


# ----------------------------------------------------------------------------------------------
# metadata


def format_metadata(values: Mapping[str, Any]) -> dict[str, str]:
    """Turn metadata values into ONNX ``metadata_props`` strings the way Ultralytics does.

    Ultralytics stores ``str(value)``: Python literals (single quotes, True/None), which
    :func:`parse_metadata` reads back with ``ast.literal_eval``. Strings are stored as they are.
    """
    return {str(k): (v if isinstance(v, str) else str(v)) for k, v in values.items()}


def check_conf(value: Any, what: str = "conf", closed: bool = False) -> float:
    """A confidence threshold as a float in (0, 1); ValueError naming ``what`` otherwise.

    A model's own threshold excludes 0 (keeps every anchor) and 1 (keeps nothing); a caller's
    may be either (``closed``), as Ultralytics allows.
    """
    interval = "[0, 1]" if closed else "(0, 1)"
    problem = ValueError(f"{what} must be a number in {interval}, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real | str):
        raise problem
    try:
        conf = float(value)
    except ValueError:
        raise problem from None
    if not (0.0 <= conf <= 1.0 if closed else 0.0 < conf < 1.0):
        raise problem
    return conf


def conf_from_metrics(metrics: Mapping[str, Any]) -> float | None:
    """The operating threshold from validation metrics: the mask ``conf_at_max_f1``.

    None when the metrics lack it or it is degenerate: a validation without a true positive
    has F1 0 at every confidence, and its argmax is the curve's first point, 0.
    """
    conf = metrics.get(CONF_METRIC)
    f1 = metrics.get("f1")
    if isinstance(f1, int | float) and not f1 > 0:
        return None
    try:
        return check_conf(conf)
    except ValueError:
        return None


def _literal(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return text


@dataclass(frozen=True)
class ModelMetadata:
    """What a segmentation ONNX file says about itself; every field is optional in the file.

    Attributes:
        names: class id -> name (empty when the file has no ``names``).
        stride: the largest stride (32 for YOLOv8).
        imgsz: (height, width) the model was exported for, or None.
        task: ``"segment"`` for segmentation models, or whatever the file says.
        batch: the export batch size (static graphs need exactly this many images).
        channels: input channels (1 or 3), or None when the file does not say.
        end2end: True when output0 holds final (K, 6 + 32) rows (NMS-free head or NMS in graph);
            None when the file does not say (the runtime then looks at the output shapes).
        args: the exporter's arguments (Ultralytics' ``args``), possibly empty.
        conf: the model's operating threshold (skysense's ``conf``), or None when absent.
        raw: every metadata prop as stored (strings).
    """

    names: dict[int, str] = field(default_factory=dict)
    stride: int = 32
    imgsz: tuple[int, int] | None = None
    task: str | None = None
    batch: int = 1
    channels: int | None = None
    end2end: bool | None = None
    args: dict[str, Any] = field(default_factory=dict)
    conf: float | None = None
    raw: dict[str, str] = field(default_factory=dict)


def _parse_imgsz(value: Any) -> tuple[int, int] | None:
    if isinstance(value, int):
        return (value, value)
    if isinstance(value, list | tuple) and len(value) == 2:
        return (int(value[0]), int(value[1]))
    if isinstance(value, list | tuple) and len(value) == 1:
        return (int(value[0]), int(value[0]))
    return None


def parse_metadata(props: Mapping[str, str]) -> ModelMetadata:
    """Read ``metadata_props`` strings (Ultralytics' Python-literal style) into a ModelMetadata.

    Unparseable or missing values fall back to the field's default: older exports lack
    ``channels``/``end2end``/``head`` (reference section 2.2). ``end2end`` is also True when
    ``args['nms']`` is True (an ``nms=True`` export embeds NMS), as Ultralytics' AutoBackend
    reads it.

    Raises:
        ValueError: ``conf`` is present but not a number in (0, 1). Unlike the other keys it
            changes what the runtime keeps, so a broken one is not silently replaced by 0.25.
    """
    raw = {str(k): str(v) for k, v in props.items()}
    names_val = _literal(raw["names"]) if "names" in raw else {}
    if isinstance(names_val, list):
        names_val = dict(enumerate(names_val))
    names = {int(k): str(v) for k, v in names_val.items()} if isinstance(names_val, dict) else {}
    args = _literal(raw.get("args", "{}"))
    args = args if isinstance(args, dict) else {}

    def as_int(key: str) -> int | None:
        v = _literal(raw[key]) if key in raw else None
        return int(v) if isinstance(v, int | float) and not isinstance(v, bool) else None

    end2end_val = _literal(raw["end2end"]) if "end2end" in raw else None
    end2end = end2end_val if isinstance(end2end_val, bool) else None
    if args.get("nms") is True:
        end2end = True
    return ModelMetadata(
        names=names,
        stride=as_int("stride") or 32,
        imgsz=_parse_imgsz(_literal(raw["imgsz"])) if "imgsz" in raw else None,
        task=raw.get("task"),
        batch=as_int("batch") or 1,
        channels=as_int("channels"),
        end2end=end2end,
        args=args,
        conf=check_conf(raw[CONF_KEY], f"metadata {CONF_KEY!r}") if CONF_KEY in raw else None,
        raw=raw,
    )


# ----------------------------------------------------------------------------------------------
# letterbox


@dataclass(frozen=True)
class Letterbox:
    """How an image was fitted into the network input (Ultralytics' LetterBox, center=True).

    Attributes:
        orig_shape: (h0, w0) of the original image.
        input_shape: (H, W) of the network input.
        new_shape: (new_h, new_w) the image was resized to before padding.
        top, left: padding above and left of the image content, in input pixels.
        gain: the scale factor min(H / h0, W / w0).
    """

    orig_shape: tuple[int, int]
    input_shape: tuple[int, int]
    new_shape: tuple[int, int]
    top: int
    left: int
    gain: float

    @property
    def gain_xy(self) -> tuple[float, float]:
        """Per-axis gains after rounding the resized size (what ``scale_boxes`` divides by)."""
        return self.new_shape[1] / self.orig_shape[1], self.new_shape[0] / self.orig_shape[0]


def letterbox_params(orig_shape: tuple[int, int], input_shape: tuple[int, int],
                     scaleup: bool = True) -> Letterbox:
    """The letterbox geometry for an image of ``orig_shape`` fitted into ``input_shape``.

    Rounding as Ultralytics: sizes with Python ``round`` (half to even), at least 1 pixel;
    half of the total pad rounded as ``round(pad/2 - 0.1)`` on the top/left, so an odd total
    puts the extra pixel at the bottom/right.
    """
    h0, w0 = int(orig_shape[0]), int(orig_shape[1])
    hin, win = int(input_shape[0]), int(input_shape[1])
    r = min(hin / h0, win / w0)
    if not scaleup:
        r = min(r, 1.0)
    new_w, new_h = max(round(w0 * r), 1), max(round(h0 * r), 1)
    top = round((hin - new_h) / 2 - 0.1)
    left = round((win - new_w) / 2 - 0.1)
    return Letterbox((h0, w0), (hin, win), (new_h, new_w), top, left, r)


def letterbox(image: np.ndarray, input_shape: tuple[int, int], pad_value: int = PAD_VALUE,
              scaleup: bool = True) -> tuple[np.ndarray, Letterbox]:
    """Resize (keeping the aspect ratio, bilinear) and pad an image to the network input size.

    Args:
        image: (h0, w0) or (h0, w0, C) uint8.
        input_shape: (H, W) target.
        pad_value: the padding value on every channel (114, as Ultralytics).
        scaleup: allow enlarging small images (Ultralytics' predictor does).

    Returns:
        The (H, W, C) image (C = 1 for a 2-D input) and its :class:`Letterbox`.
    """
    box = letterbox_params(image.shape[:2], input_shape, scaleup)
    new_h, new_w = box.new_shape
    img = image
    if (img.shape[0], img.shape[1]) != (new_h, new_w):
        img = cv2.resize(img, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    if img.ndim == 2:
        img = img[..., None]
    hin, win = box.input_shape
    out = np.full((hin, win, img.shape[2]), pad_value, dtype=img.dtype)
    out[box.top:box.top + new_h, box.left:box.left + new_w] = img
    return out, box


def scale_boxes(boxes: np.ndarray, box: Letterbox, clip: bool = True) -> np.ndarray:
    """Map xyxy boxes from network-input pixels back to original-image pixels.

    Subtracts the top/left pad and divides by the per-axis gains of the rounded resize, then
    clips to the image, exactly as Ultralytics' ``scale_boxes``.
    """
    out = np.array(boxes, dtype=np.float32, copy=True).reshape(-1, 4)
    gx, gy = box.gain_xy
    out[:, [0, 2]] = (out[:, [0, 2]] - box.left) / gx
    out[:, [1, 3]] = (out[:, [1, 3]] - box.top) / gy
    if clip:
        h0, w0 = box.orig_shape
        out[:, [0, 2]] = out[:, [0, 2]].clip(0, w0)
        out[:, [1, 3]] = out[:, [1, 3]].clip(0, h0)
    return out


def unscale_boxes(boxes: np.ndarray, box: Letterbox) -> np.ndarray:
    """The inverse of :func:`scale_boxes` without clipping: original pixels -> input pixels."""
    out = np.array(boxes, dtype=np.float32, copy=True).reshape(-1, 4)
    gx, gy = box.gain_xy
    out[:, [0, 2]] = out[:, [0, 2]] * gx + box.left
    out[:, [1, 3]] = out[:, [1, 3]] * gy + box.top
    return out
