"""What a skysense checkpoint is, and one line saying why a file is not one.

Checkpoints are read with ``torch.load(weights_only=True)``, so loading one never runs code.
A file that needs code to unpickle (an Ultralytics ``.pt``, any pickled model object) makes
torch raise a long message that advises ``weights_only=False``, exactly what must not be done
with a file from elsewhere; :func:`refusal` replaces it with one line that says what the file
is. torch-free: it looks at the file's bytes only. A file that is neither of torch's two
layouts (a zip, or a legacy pickle) is named as such from its first bytes (:func:`sniff`)
before anything else is said about it: torch's own error for random bytes is an unpickling
error, which used to read as "pickles code objects".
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


#: how torch.save files start: a zip (local file header, or an empty archive's end record)
#: or a legacy pickle (the PROTO opcode, protocol 2 and up).
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_PICKLE_PROTO = 0x80
_SHOWN_BYTES = 8


def sniff(path: str | Path) -> str | None:
    """Why ``path`` cannot be a torch checkpoint by its first bytes, or None if it may be one.

    Returns:
        One line such as ``not a skysense checkpoint (neither a zip nor a pickle: starts with
        3f a1 07 ...)``; a file that starts as text says so too (a Git LFS pointer or an HTML
        page saved in place of the weights is the usual case).
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        return f"cannot read: {exc.strerror or exc}"
    if not head:
        return "not a skysense checkpoint (empty file, 0 bytes)"
    if head.startswith(_ZIP_MAGIC) or head[0] == _PICKLE_PROTO:
        return None
    shown = " ".join(f"{b:02x}" for b in head[:_SHOWN_BYTES])
    more = " ..." if len(head) > _SHOWN_BYTES else ""
    text = head.split(b"\n")[0][:40]
    if text.isascii() and text.decode("ascii").isprintable() and len(text) >= 4:
        more += f", text {text.decode('ascii')!r}"
    return f"not a skysense checkpoint (neither a zip nor a pickle: starts with {shown}{more})"


def refusal(path: str | Path, exc: BaseException) -> str:
    """One line for a checkpoint that ``torch.load(weights_only=True)`` refused."""
    not_torch = sniff(path)
    if not_torch is not None:
        return not_torch
    data = _pickle_bytes(Path(path))
    if b"ultralytics" in data:
        return ("not a skysense checkpoint: this is an Ultralytics one (export it with "
                "'yolo export format=onnx' and use the .onnx file)")
    text = str(exc)
    if "weights_only" in text or "Unsupported global" in text or "pickle" in type(exc).__name__:
        return "not a skysense checkpoint (it pickles code objects, which skysense never loads)"
    first = text.strip().splitlines()[0][:150] if text.strip() else ""
    return f"not a readable PyTorch checkpoint ({type(exc).__name__}{': ' if first else ''}{first})"
