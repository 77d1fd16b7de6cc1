"""skysense: electro-optical cloud detection for UAV sense and avoid.

The top level holds only the version; import the subpackages you need
(``skysense.inference``, ``skysense.geometry`` ...). Importing skysense does no I/O. It does
set ``ORT_DISABLE_TELEMETRY=1`` unless already set, so that onnxruntime, imported later by
skysense or by anyone, sends no telemetry and writes no event store (``formats.onnx_session``).
"""

import os as _os

_os.environ.setdefault("ORT_DISABLE_TELEMETRY", "1")

__version__ = "0.1.0"
__all__ = ["__version__"]
