"""Shape and range checks at API boundaries, raising named errors instead of bare asserts."""

from __future__ import annotations

import numpy as np

from skysense.core.errors import ConfigError, ShapeError


def check_shape(array: np.ndarray, expected: list[int | str], name: str = "array") -> np.ndarray:
    """Check an array's shape against a pattern.

    Args:
        array: the array to check.
        expected: one entry per dimension: an int must match exactly, a str names a free
            dimension; equal names must have equal sizes. ``"*"`` as the first entry allows any
            number of leading dimensions.
        name: the argument's name, used in the message.

    Returns:
        The array, so the check can be used inline.

    Raises:
        ShapeError: the shape does not fit.

    Example:
        >>> check_shape(np.zeros((5, 2)), ["N", 2]).shape
        (5, 2)
    """
    shape = tuple(np.shape(array))
    pattern = list(expected)
    if pattern and pattern[0] == "*":
        pattern = pattern[1:]
        if len(shape) < len(pattern):
            raise ShapeError(name, shape, expected)
        shape_tail = shape[len(shape) - len(pattern) :]
    else:
        if len(shape) != len(pattern):
            raise ShapeError(name, shape, expected)
        shape_tail = shape
    bound: dict[str, int] = {}
    for size, want in zip(shape_tail, pattern, strict=True):
        if isinstance(want, int):
            if size != want:
                raise ShapeError(name, shape, expected)
        elif bound.setdefault(want, size) != size:
            raise ShapeError(name, shape, expected)
    return array


def check_range(
    value: float,
    name: str,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Check that a scalar lies in a range; raise ConfigError naming it otherwise.

    Example:
        >>> check_range(5.0, "speed_kt", low=0, low_open=True)
        5.0
    """
    v = float(value)
    if not np.isfinite(v):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    if low is not None and (v < low or (low_open and v == low)):
        op = ">" if low_open else ">="
        raise ConfigError(f"{name} must be {op} {low}, got {value!r}")
    if high is not None and (v > high or (high_open and v == high)):
        op = "<" if high_open else "<="
        raise ConfigError(f"{name} must be {op} {high}, got {value!r}")
    return v
