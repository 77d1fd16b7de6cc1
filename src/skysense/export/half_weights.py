"""Float16 storage of an ONNX model's weights, with float32 compute.

Half the file for the same graph: each large float32 initializer is stored as float16 and
cast back to float32 by a ``Cast`` node. onnxruntime folds those casts into float32 constants
when it loads the model, so inference runs the float32 graph at float32 speed; only the
weights are rounded (about 5e-4 relative), which the parity check bounds with ``HALF_RTOL``.

Written by hand because the maintained converters do something else:
onnxconverter-common's ``convert_float_to_float16`` and onnxslim's fp16 mode move the
*computation* to float16 (slow on CPUs without fp16 units and less accurate), and
onnxruntime's quantizers change the operators to integer ones.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Initializers with fewer elements stay float32 (biases and scalars: no size to win).
MIN_ELEMENTS = 64
#: Relative part of the parity bound for a model with float16-stored weights. Measured on two
#: trained n models: boxes move by up to 7e-4, mask coefficients by up to 3.7e-3 and prototypes
#: by 9e-4 (320 px model) and 5.9e-3 (384x288 model, the shipped one) of their largest value;
#: the union masks of 40 held-out images agree with the float32 export's to IoU 0.9995 and
#: 0.999, at the same speed. 1e-2 leaves room for other trainings; real export bugs are off
#: by whole units.
HALF_RTOL = 1e-2


def store_weights_fp16(proto: Any, min_elements: int = MIN_ELEMENTS) -> Any:
    """Return ``proto`` (an ``onnx.ModelProto``, changed in place) with float16-stored weights."""
    from onnx import TensorProto, helper, numpy_helper

    graph = proto.graph
    casts, halves = [], []
    for init in list(graph.initializer):
        if init.data_type != TensorProto.FLOAT or int(np.prod(init.dims)) < min_elements:
            continue
        half = numpy_helper.from_array(
            numpy_helper.to_array(init).astype(np.float16), f"{init.name}__fp16"
        )
        halves.append(half)
        casts.append(
            helper.make_node(
                "Cast", [half.name], [init.name], to=TensorProto.FLOAT, name=f"{init.name}__cast"
            )
        )
        graph.initializer.remove(init)
    graph.initializer.extend(halves)
    for node in reversed(casts):  # the casts first: the graph stays topologically sorted
        graph.node.insert(0, node)
    return proto
