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
