"""Error types. The CLI prints a SkysenseError as one line and exits 1; anything else is a bug."""

from __future__ import annotations

from pathlib import Path


class SkysenseError(Exception):
    """Base of every error that is the user's input, not a bug.

    Args:
        message: what is wrong and, where possible, how to fix it.
        path: the file or folder the problem is in, put in front of the message.
    """

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = None if path is None else Path(path)
        self.message = message
        super().__init__(f"{path}: {message}" if path is not None else message)


class ConfigError(SkysenseError):
    """A configuration file or option is invalid (unknown key, wrong type, impossible value)."""


class DataError(SkysenseError):
    """A dataset, clip, image or label file is missing, unreadable or inconsistent."""


class ModelFormatError(SkysenseError):
    """A model file is not one skysense can run (not ONNX, wrong outputs, wrong channels)."""


class ShapeError(SkysenseError, ValueError):
    """An array has another shape than a function expects.

    Args:
        name: the argument's name.
        actual: the shape received.
        expected: the expected shape, with names for free dimensions (e.g. ``["N", 2]``).
    """

    def __init__(self, name: str, actual: tuple[int, ...], expected: list[int | str]) -> None:
        self.actual = tuple(actual)
        self.expected = list(expected)
        shown = "(" + ", ".join(str(e) for e in expected) + ")"
        super().__init__(f"{name} has shape {self.actual}, expected {shown}")


class WriteError(SkysenseError):
    """The system refused a write (permission, read-only or full filesystem, a file in the way).

    Raised by ``skysense.core.files`` in place of the OSError, so every command reports it as
    one line; what was there before is kept.

    Args:
        path: the path the user asked for, or the file that failed (never a hidden staging name).
        reason: what happened, in words (``"read-only filesystem"``).
        kept: the earlier output that is still in place, said in the message, or None.
        what: the kind of output that was kept (``"run"``).
    """

    def __init__(self, path: str | Path, reason: str, kept: str | Path | None = None,
                 what: str = "output") -> None:
        self.reason, self.what = reason, what
        self.kept = None if kept is None else Path(kept)
        note = "" if kept is None else f"; the earlier {what} at {kept} was kept"
        super().__init__(f"cannot write {path}: {reason}{note}")
        self.path = Path(path)
