"""The one way skysense opens onnxruntime: with its telemetry off, before anything else.

Official onnxruntime builds carry Microsoft's 1DS telemetry: on import they create a device
id and an event store under ``~/.cache/Microsoft/DeveloperTools/.onnxruntime`` and may upload
events. An on-board computer or an offline lab must not do that, so onnxruntime is imported
here only, with ``ORT_DISABLE_TELEMETRY=1`` set first (onnxruntime's own switch; it acts at
import, so ``skysense/__init__`` sets it too, for code that imports onnxruntime itself after
skysense) and ``disable_telemetry_events()`` called before the first session (the API
switch, for a process that imported onnxruntime earlier). ``ORT_DISABLE_TELEMETRY`` set by
the user is left as it is.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

TELEMETRY_ENV = "ORT_DISABLE_TELEMETRY"


def import_onnxruntime() -> ModuleType:
    """onnxruntime, with its telemetry switched off (see the module docstring)."""
    os.environ.setdefault(TELEMETRY_ENV, "1")
    import onnxruntime as ort

    if os.environ.get(TELEMETRY_ENV) == "1":
        ort.disable_telemetry_events()
    return ort


def open_session(path: str | Path, threads: int | None = None,
                 providers: Sequence[str] | None = None) -> Any:
    """An ``onnxruntime.InferenceSession`` on the CPU (quiet logs, one inter-op thread).

    Args:
        path: the ``.onnx`` file.
        threads: intra-op threads (None: onnxruntime's default, all cores).
        providers: execution providers (default: CPU only).

    Raises:
        Exception: whatever onnxruntime raises for a file it cannot load (callers turn it
            into a ModelFormatError naming the file).
    """
    ort = import_onnxruntime()
    opts = ort.SessionOptions()
    opts.log_severity_level = 3
    opts.inter_op_num_threads = 1
    if threads:
        opts.intra_op_num_threads = int(threads)
    return ort.InferenceSession(str(path), sess_options=opts,
                                providers=list(providers or ["CPUExecutionProvider"]))
