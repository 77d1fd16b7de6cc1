"""What a skysense checkpoint is, and one line saying why a file is not one.

Checkpoints are read with ``torch.load(weights_only=True)``, so loading one never runs code.
A file that needs code to unpickle (an Ultralytics ``.pt``, any pickled model object) makes
torch raise a long message that advises ``weights_only=False``, exactly what must not be done
with a file from elsewhere; :func:`refusal` replaces it with one line that says what the file
is. torch-free: it looks at the file's bytes only.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

FORMAT = "skysense-checkpoint/1"
_SCAN_BYTES = 1 << 20


def _pickle_bytes(path: Path) -> bytes:
    """The pickle inside a checkpoint (torch's zip layout), or the file's first megabyte."""
    try:
        with zipfile.ZipFile(path) as z:
            names = [n for n in z.namelist() if n.endswith("data.pkl")]
            return z.read(names[0])[:_SCAN_BYTES] if names else b""
    except (zipfile.BadZipFile, OSError, KeyError):
        try:
            with open(path, "rb") as fh:
                return fh.read(_SCAN_BYTES)
        except OSError:
            return b""


def refusal(path: str | Path, exc: BaseException) -> str:
    """One line for a checkpoint that ``torch.load(weights_only=True)`` refused."""
    data = _pickle_bytes(Path(path))
    if b"ultralytics" in data:
        return ("not a skysense checkpoint: this is an Ultralytics one (export it with "
                "'yolo export format=onnx' and use the .onnx file)")
    text = str(exc)
    if "weights_only" in text or "Unsupported global" in text or "pickle" in type(exc).__name__:
        return "not a skysense checkpoint (it pickles code objects, which skysense never loads)"
    first = text.strip().splitlines()[0][:150] if text.strip() else ""
    return f"not a readable PyTorch checkpoint ({type(exc).__name__}{': ' if first else ''}{first})"
