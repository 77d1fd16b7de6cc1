"""How large an image or a buffer skysense will allocate: the limits, checked before the work.

A small file can ask for a huge allocation: a 2.6 MB PNG of one colour decodes to 30000x30000
pixels (2.7 GB), an ONNX model may declare a 65536x65536 input, a ``grid.cell_m`` of 0.01 m
makes a dense display window of 10^13 cells. Every reader and allocator asks this module
first, with the size it read from a header or a shape, and refuses with the figure and the
limit instead of running out of memory. The limits (both overridable by the environment):

- ``SKYSENSE_MAX_PIXELS``: the most pixels of one image, default 100,000,000 (100 MP; Pillow's
  decompression-bomb guard has the same order, 89 MP). Frames, dataset images and masks, bag
  images, ``segment`` inputs and the camera a clip.yaml declares are held to it.
- ``SKYSENSE_MAX_BUFFER_MB``: the most MiB of one buffer skysense sizes from a configuration
  or a model (a model's input tensors, the occupancy grid's dense window), default 2048.

The values are read from the environment on every check, so a test or a long-lived process
can change them. Units: pixels, MP = 10^6 pixels; bytes, shown in binary units (MiB, GiB).
"""

from __future__ import annotations

import os
from pathlib import Path

from skysense.core.errors import ConfigError, DataError, SkysenseError

MAX_PIXELS_ENV = "SKYSENSE_MAX_PIXELS"
MAX_BUFFER_ENV = "SKYSENSE_MAX_BUFFER_MB"
DEFAULT_MAX_PIXELS = 100_000_000
DEFAULT_MAX_BUFFER_MB = 2048


def _env_int(name: str, default: int, unit: str) -> int:
    raw = os.environ.get(name, "").strip().replace("_", "")
    if not raw:
        return default
    try:
        value = int(raw)
    except ValueError:
        value = 0
    if value <= 0:
        raise ConfigError(f"{name} must be a positive whole number of {unit}, "
                          f"got {os.environ[name]!r:.40}")
    return value


def max_pixels() -> int:
    """The most pixels of one image (``SKYSENSE_MAX_PIXELS``, default 100,000,000).

    Raises:
        ConfigError: the variable is set but not a positive whole number.
    """
    return _env_int(MAX_PIXELS_ENV, DEFAULT_MAX_PIXELS, "pixels")


def max_buffer_bytes() -> int:
    """The most bytes of one buffer sized from a config or model (``SKYSENSE_MAX_BUFFER_MB``
    MiB, default 2048).

    Raises:
        ConfigError: the variable is set but not a positive whole number.
    """
    return _env_int(MAX_BUFFER_ENV, DEFAULT_MAX_BUFFER_MB, "MiB") * 2**20


def megapixels(pixels: int) -> str:
    """``900 MP``, ``12.3 MP``, ``0.31 MP``: three significant figures at most."""
    mp = pixels / 1e6
    return f"{mp:.0f} MP" if mp >= 100 else f"{mp:.3g} MP"


def format_bytes(nbytes: float) -> str:
    """Bytes in binary units, three significant figures: ``2 GiB``, ``51.5 GiB``, ``116 TiB``."""
    value = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if value < 1024 or unit == "PiB":
            return f"{value:.3g} {unit}" if value < 1000 else f"{value:.0f} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def pixels_problem(width: int, height: int, what: str = "image") -> str | None:
    """The sentence refusing a ``width`` x ``height`` ``what`` over the pixel limit, or None.

    For callers that collect problems instead of raising (clip checks, bag imports).
    """
    limit = max_pixels()
    pixels = int(width) * int(height)
    if pixels <= limit:
        return None
    return (f"{what} {int(width)}x{int(height)} = {megapixels(pixels)} is over the "
            f"{megapixels(limit)} limit ({MAX_PIXELS_ENV}; raise it to read larger images)")


def check_pixels(width: int, height: int, source: str | Path | None, what: str = "image") -> None:
    """Refuse an image of ``width`` x ``height`` pixels over ``SKYSENSE_MAX_PIXELS``.

    Call it with the size read from the header, before decoding.

    Raises:
        DataError: naming ``source`` (the file) and the figure, e.g. ``image 30000x30000 =
            900 MP is over the 100 MP limit (SKYSENSE_MAX_PIXELS; ...)``.
    """
    problem = pixels_problem(width, height, what)
    if problem is not None:
        raise DataError(problem, source)


def buffer_problem(nbytes: int, what: str, hint: str = "") -> str | None:
    """The sentence refusing a buffer of ``nbytes`` over the budget, or None.

    Args:
        nbytes: the buffer's size, bytes.
        what: what it is, with its shape (``"input 1x3x65536x65536 float32"``).
        hint: what to change, said after the budget (``"use a larger grid.cell_m"``).
    """
    budget = max_buffer_bytes()
    if nbytes <= budget:
        return None
    tail = f"; {hint}" if hint else ""
    return (f"{what} needs {format_bytes(nbytes)}, over the {format_bytes(budget)} budget "
            f"({MAX_BUFFER_ENV}){tail}")


def check_buffer(
    nbytes: int,
    what: str,
    source: str | Path | None,
    hint: str = "",
    error: type[SkysenseError] = ConfigError,
) -> None:
    """Refuse a buffer of ``nbytes`` over ``SKYSENSE_MAX_BUFFER_MB``, before allocating it.

    Args:
        nbytes: the buffer's size, bytes (an estimate from shapes and dtypes).
        what: what it is, with its shape.
        source: the file whose contents asked for it (config, model), or None.
        hint: what to change, said after the budget.
        error: the error type: ConfigError for a configuration, ModelFormatError for a model.

    Raises:
        ``error``: naming ``source``, the size and the budget.
    """
    problem = buffer_problem(nbytes, what, hint)
    if problem is not None:
        raise error(problem, source)
