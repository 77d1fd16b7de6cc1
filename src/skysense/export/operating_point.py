"""The operating threshold an ONNX file carries as ``conf`` (DESIGN.md, Models).

A model's scores are only meaningful against its own calibration: a fixed 0.25 sits in the
middle of the score range of a model whose validation F1 peaks at 0.24, and its masks flicker
from frame to frame. So the export writes the validation confidence of maximum mask F1
(``conf_at_max_f1`` of the checkpoint's metrics) and the runtime uses it.

This module is torch-free: :func:`set_model_conf` adds ``conf`` to a file exported before the
key existed, from the metrics the file carries (``skysense_metrics``)::

    python -m skysense.export.operating_point model.onnx            # from its own metrics
    python -m skysense.export.operating_point model.onnx --conf 0.3 # or a given threshold
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from skysense.core.errors import ConfigError, ModelFormatError, SkysenseError
from skysense.core.files import write_bytes_atomic
from skysense.formats.model import CONF_KEY, CONF_METRIC, check_conf, conf_from_metrics

#: The metadata key holding the training-time metrics (JSON).
METRICS_KEY = "skysense_metrics"


def _given_conf(conf: float, what: str = "--conf") -> float:
    try:
        return check_conf(conf, what)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def export_conf(ckpt: Mapping[str, Any], conf: float | None = None) -> tuple[float | None, str]:
    """The ``conf`` an export writes, and its source.

    Args:
        ckpt: the checkpoint (its ``metrics`` hold the validation's ``conf_at_max_f1``).
        conf: a given threshold, which wins.

    Returns:
        (conf, ``"argument"``), (conf, ``"checkpoint"``), or (None, ``"none"``) when the
        checkpoint has no usable max-F1 confidence (none is written; the runtime uses 0.25).

    Raises:
        ConfigError: ``conf`` is not in (0, 1).
    """
    if conf is not None:
        return _given_conf(conf), "argument"
    found = conf_from_metrics(dict(ckpt.get("metrics") or {}))
    return (found, "checkpoint") if found is not None else (None, "none")


def stored_metrics(props: Mapping[str, str], path: str | os.PathLike) -> dict[str, Any]:
    """The ``skysense_metrics`` of a file's metadata props ({} when absent).

    Raises:
        ModelFormatError: the value is not a JSON object.
    """
    text = props.get(METRICS_KEY)
    if text is None:
        return {}
    try:
        metrics = json.loads(text)
    except json.JSONDecodeError:
        metrics = None
    if not isinstance(metrics, dict):
        raise ModelFormatError(f"metadata {METRICS_KEY!r} is not a JSON object", path)
    return metrics


def set_model_conf(path: str | os.PathLike, conf: float | None = None,
                   out: str | os.PathLike | None = None) -> float:
    """Write ``conf`` into an ONNX file's metadata (replacing one already there).

    Args:
        path: the ``.onnx`` file.
        conf: the threshold; default the file's own ``skysense_metrics`` ``conf_at_max_f1``.
        out: where to write (default: ``path`` itself, replaced atomically).

    Returns:
        The threshold written.

    Raises:
        ModelFormatError: the file is not ONNX, or carries no usable ``conf_at_max_f1`` and
            no ``conf`` was given.
        ConfigError: ``conf`` is not in (0, 1).
    """
    from skysense.core.optional import require

    onnx = require("onnx", "editing ONNX metadata")
    src = Path(path)
    if not src.is_file():
        raise ModelFormatError("model file not found", src)
    try:
        proto = onnx.load(str(src))
    except Exception as exc:  # protobuf's DecodeError and friends
        raise ModelFormatError(f"not a readable ONNX model ({type(exc).__name__})", src) from None
    props = {p.key: p.value for p in proto.metadata_props}
    if conf is not None:
        value = _given_conf(conf)
    else:
        found = conf_from_metrics(stored_metrics(props, src))
        if found is None:
            raise ModelFormatError(
                f"no usable {CONF_METRIC!r} in its {METRICS_KEY!r} metadata; give --conf", src)
        value = found
    keep = [(p.key, p.value) for p in proto.metadata_props if p.key != CONF_KEY]
    del proto.metadata_props[:]
    for k, v in keep:
        proto.metadata_props.add(key=k, value=v)
        if k == "end2end":  # where an export puts it: after Ultralytics' keys
            proto.metadata_props.add(key=CONF_KEY, value=str(value))
    if CONF_KEY not in {p.key for p in proto.metadata_props}:
        proto.metadata_props.add(key=CONF_KEY, value=str(value))
    dst = Path(out) if out is not None else src
    write_bytes_atomic(dst, proto.SerializeToString())
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m skysense.export.operating_point FILE.onnx [--conf C] [--out FILE]``."""
    parser = argparse.ArgumentParser(
        prog="python -m skysense.export.operating_point",
        description="Write the operating threshold 'conf' into an ONNX model's metadata "
                    "(default: its stored validation confidence of maximum mask F1).")
    parser.add_argument("model", help="the .onnx file")
    parser.add_argument("--conf", type=float, default=None, help="write this threshold instead")
    parser.add_argument("--out", default=None, help="write a copy here (default: in place)")
    args = parser.parse_args(argv)
    try:
        value = set_model_conf(args.model, args.conf, args.out)
    except SkysenseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"{args.out or args.model}: conf = {value:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
