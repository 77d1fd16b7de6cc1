"""Tiny ONNX files in the YOLOv8-seg layout whose outputs are fixed arrays (for tests and demos).

A decoder is best tested on outputs whose right answer is known by hand: this writes a graph that
takes ``images`` (N, C, H, W) and returns the given ``output0`` / ``output1`` for every image
(broadcast over the batch), with metadata props in Ultralytics' style. Built with
``onnx.helper``; no torch needed.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from skysense.core.optional import require
from skysense.formats.model import INPUT_NAME, OUTPUT_DETECTIONS, OUTPUT_PROTOS, format_metadata


def write_fixed_output_model(
    path: str | os.PathLike,
    output0: np.ndarray,
    output1: np.ndarray,
    input_shape: tuple[Any, Any, Any, Any] = ("batch", 3, 64, 64),
    metadata: Mapping[str, Any] | None = None,
    float16: bool = False,
    opset: int = 17,
) -> Path:
    """Write an ONNX model that returns fixed detections and prototypes.

    Args:
        path: the ``.onnx`` file to write.
        output0: (4 + nc + 32, A) raw head rows or (K, 6 + 32) end-to-end rows, one image's worth.
        output1: (32, mh, mw) prototypes, one image's worth.
        input_shape: (N, C, H, W); str entries become dynamic dimensions.
        metadata: metadata props (written with ``str()`` as Ultralytics does).
        float16: float16 input and outputs (as a GPU ``half`` export).
        opset: ONNX opset.

    Returns:
        The path written.
    """
    onnx = require("onnx", "writing ONNX models")
    from onnx import TensorProto, helper, numpy_helper

    io_type = TensorProto.FLOAT16 if float16 else TensorProto.FLOAT
    c0 = numpy_helper.from_array(np.asarray(output0, np.float32)[None], "c0")
    c1 = numpy_helper.from_array(np.asarray(output1, np.float32)[None], "c1")
    zero = numpy_helper.from_array(np.zeros(1, np.float32), "zero")
    nodes = []
    x = INPUT_NAME
    if float16:
        nodes.append(helper.make_node("Cast", [x], ["x32"], to=TensorProto.FLOAT))
        x = "x32"
    # (N,1,1,1) zeros that carry the batch size, so outputs broadcast to (N, ...).
    nodes += [
        helper.make_node("ReduceMean", [x], ["m"], axes=[1, 2, 3], keepdims=1),
        helper.make_node("Mul", ["m", "zero"], ["z4"]),
        helper.make_node("Squeeze", ["z4", "ax3"], ["z3"]),
        helper.make_node("Add", ["z4", "c1"], ["p32"]),
        helper.make_node("Add", ["z3", "c0"], ["d32"]),
    ]
    axes = numpy_helper.from_array(np.array([3], np.int64), "ax3")
    outs = {"d32": OUTPUT_DETECTIONS, "p32": OUTPUT_PROTOS}
    for src, dst in outs.items():
        if float16:
            nodes.append(helper.make_node("Cast", [src], [dst], to=TensorProto.FLOAT16))
        else:
            nodes.append(helper.make_node("Identity", [src], [dst]))
    batch = input_shape[0]
    graph = helper.make_graph(
        nodes, "fixed_yolov8_seg",
        [helper.make_tensor_value_info(INPUT_NAME, io_type, list(input_shape))],
        [helper.make_tensor_value_info(OUTPUT_DETECTIONS, io_type, [batch, *output0.shape]),
         helper.make_tensor_value_info(OUTPUT_PROTOS, io_type, [batch, *output1.shape])],
        [c0, c1, zero, axes],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 8
    for k, v in format_metadata(metadata or {}).items():
        model.metadata_props.add(key=k, value=v)
    onnx.checker.check_model(model)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(out))
    return out
