"""Shape and range checks at API boundaries, raising named errors instead of bare asserts.

Config dataclasses declare their fields' ranges once, with ``typing.Annotated`` and the
annotated-types vocabulary (``Gt``, ``Ge``, ``Lt``, ``Le``, ``Interval``, ``Len``, plus
``AllowInf``, ``OneOf`` and ``Label`` of ours); ``@checked`` and ``core.config`` enforce them.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
import os
import types
import typing
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
from annotated_types import (
    BaseMetadata,
    Ge,
    GroupedMetadata,
    Gt,
    Interval,
    Le,
    Len,
    Lt,
    MaxLen,
    MinLen,
)

from skysense.core.errors import ConfigError, ShapeError

T = TypeVar("T")

__all__ = [
    "AllowInf",
    "Ge",
    "Gt",
    "Interval",
    "Label",
    "Le",
    "Len",
    "Lt",
    "OneOf",
    "check_constraints",
    "check_fields",
    "check_range",
    "check_shape",
    "check_typed",
    "checked",
]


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
    try:
        v = float(value)
    except (OverflowError, TypeError, ValueError):
        v = math.nan
    if not np.isfinite(v):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    if low is not None and (v < low or (low_open and v == low)):
        op = ">" if low_open else ">="
        raise ConfigError(f"{name} must be {op} {low}, got {value!r}")
    if high is not None and (v > high or (high_open and v == high)):
        op = "<" if high_open else "<="
        raise ConfigError(f"{name} must be {op} {high}, got {value!r}")
    return v


# --- Value checks declared on the fields ----------------------------------------------------
#
# A config dataclass states each field's range once, on its annotation, in the annotated-types
# vocabulary (the one pydantic reads): ``cell_m: Annotated[float, Gt(0)] = 300.0``. Two places
# enforce it with the same words: ``core.config`` while it reads a file (naming the file and
# the key path), and ``@checked`` from the class's ``__post_init__`` for Python construction
# and ``dataclasses.replace``. Every float is finite unless the field carries ``AllowInf``;
# bool is never an int. Hand-written here (not pydantic) so the classes stay plain frozen
# dataclasses and the loader keeps its own unknown-key and "did you mean" messages.


@dataclass(frozen=True)
class _AllowInf(BaseMetadata):
    """A float field that may be ±inf (NaN is still refused)."""


#: the marker itself (written without parentheses: ``Annotated[float, Ge(0), AllowInf]``)
AllowInf = _AllowInf()


@dataclass(frozen=True, init=False)
class OneOf(BaseMetadata):
    """A field whose value must be one of ``choices`` (a near miss gets a "did you mean")."""

    choices: tuple[Any, ...]

    def __init__(self, *choices: Any) -> None:
        object.__setattr__(self, "choices", tuple(choices))


@dataclass(frozen=True)
class Label(BaseMetadata):
    """The name messages give the field when it is built from Python (e.g. a CLI option)."""

    text: str


#: the most characters of a refused value a message shows
_SHOWN = 60
#: ints beyond int64 would overflow numpy and OpenCV wherever they go
_INT_LIMIT = 2**63


def shown(value: Any) -> str:
    """``repr(value)`` cut to one short line for a message."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond Python's 4300 printable digits, or a list holding one
        if isinstance(value, int):
            return f"an integer of {value.bit_length()} bits"
        return f"a {type(value).__name__} too large to show"
    return text if len(text) <= _SHOWN else text[: _SHOWN - 4] + " ..."


def _flat(metadata: Iterable[Any]) -> list[Any]:
    """The metadata with ``Interval`` and ``Len`` opened into their bounds."""
    meta = tuple(metadata)
    try:
        return list(_flat_cached(meta))
    except TypeError:  # unhashable metadata of someone else's
        return list(_flat_open(meta))


@functools.lru_cache(maxsize=1024)
def _flat_cached(meta: tuple[Any, ...]) -> tuple[Any, ...]:
    # cached: GroupedMetadata is a runtime Protocol, and isinstance on it is slow
    return _flat_open(meta)


def _flat_open(meta: tuple[Any, ...]) -> tuple[Any, ...]:
    out: list[Any] = []
    for m in meta:
        out.extend(_flat_open(tuple(m)) if isinstance(m, GroupedMetadata) else [m])
    return tuple(out)


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def describe(metadata: Iterable[Any], finite: bool = True) -> str:
    """The words for a field's constraints: ``"in (0, 1]"``, ``"> 0 and finite"``, ...

    Example:
        >>> describe([Gt(0)])
        '> 0 and finite'
        >>> describe([Interval(gt=0, le=1)])
        'in (0, 1]'
    """
    meta = _flat(metadata)
    low = next((m for m in meta if isinstance(m, (Gt, Ge))), None)
    high = next((m for m in meta if isinstance(m, (Lt, Le))), None)
    if low is not None and high is not None:
        words = (
            ("(" if isinstance(low, Gt) else "[") + f"{_fmt(_bound(low))}, {_fmt(_bound(high))}"
            + (")" if isinstance(high, Lt) else "]")
        )
        words = "in " + words
    elif low is not None:
        words = f"{'>' if isinstance(low, Gt) else '>='} {_fmt(_bound(low))}"
    elif high is not None:
        words = f"{'<' if isinstance(high, Lt) else '<='} {_fmt(_bound(high))}"
    else:
        return "a finite number" if finite else "a number"
    if finite and (low is None or high is None):
        words += " and finite"
    return words


def _bound(m: Any) -> Any:
    return m.gt if isinstance(m, Gt) else m.ge if isinstance(m, Ge) else (
        m.lt if isinstance(m, Lt) else m.le
    )


def check_constraints(
    value: Any, metadata: Iterable[Any], key: str, number: bool, integer: bool = False
) -> Any:
    """Check ``value`` against a field's annotated-types constraints (and finiteness).

    Args:
        value: the value, already of the field's type.
        metadata: the field's ``Annotated`` metadata (``Gt``, ``Interval``, ``Len``, ``OneOf``,
            ``AllowInf``; others are ignored).
        key: the key path named in the message (``grid.cell_m``).
        number: the field is a number (ranges and finiteness apply).
        integer: the field is an int (within int64 instead of finite).

    Raises:
        ConfigError: ``"<key> must be <constraint>, got <value>"``.
    """
    meta = _flat(metadata)
    allow_inf = any(isinstance(m, _AllowInf) for m in meta)
    if number and integer:
        if _out_of_range(value, meta):
            raise ConfigError(f"{key} must be {describe(meta, finite=False)}, got {shown(value)}")
        if abs(int(value)) >= _INT_LIMIT:
            raise ConfigError(f"{key} must be an integer below 2**63 in size, got {shown(value)}")
    elif number and (_not_finite(value, allow_inf) or _out_of_range(value, meta)):
        words = describe(meta, finite=not allow_inf)
        raise ConfigError(f"{key} must be {words}, got {shown(value)}")
    low = max((m.min_length for m in meta if isinstance(m, MinLen)), default=0)
    high = min((m.max_length for m in meta if isinstance(m, MaxLen)), default=None)
    if (low or high is not None) and not low <= len(value) <= (high if high is not None else 1e300):
        raise ConfigError(f"{key} must have {_len_words(low, high)}, got {len(value)}")
    for m in meta:
        if isinstance(m, OneOf) and value not in m.choices:
            near = difflib.get_close_matches(str(value), [str(c) for c in m.choices], n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            choices = ", ".join(repr(c) for c in m.choices)
            raise ConfigError(f"{key} must be one of {choices}, got {shown(value)}{hint}")
    return value


def _out_of_range(value: Any, meta: list[Any]) -> bool:
    for m in meta:
        if (
            (isinstance(m, Gt) and not value > m.gt)
            or (isinstance(m, Ge) and not value >= m.ge)
            or (isinstance(m, Lt) and not value < m.lt)
            or (isinstance(m, Le) and not value <= m.le)
        ):
            return True
    return False


def _not_finite(value: Any, allow_inf: bool) -> bool:
    try:
        v = float(value)
    except OverflowError:  # an int beyond any float
        v = math.inf
    return math.isnan(v) or (math.isinf(v) and not allow_inf)


def _len_words(low: int, high: int | None) -> str:
    if high is None:
        return f"at least {low} item{'s' if low != 1 else ''}"
    if high == low:
        return f"{low} items"
    return f"{low} to {high} items"


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_typed(tp: Any, value: Any, key: str, finite: bool = True) -> None:  # noqa: C901
    """Check a value built from Python against its field's type hint and constraints.

    The loader converts YAML (ints into float fields, lists into tuples) before it gets
    here; from Python an int for a float and a list for a tuple are accepted as they are.
    Nested dataclasses check themselves when they are built.

    Raises:
        ConfigError: ``"<key> must be ..., got ..."``.
    """
    origin = typing.get_origin(tp)
    if origin is Annotated:
        base, *meta = typing.get_args(tp)
        check_typed(base, value, key, finite=base not in (int, float))
        check_constraints(value, meta, key, number=base in (int, float), integer=base is int)
        return
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(tp)):
            return
        if len(args) == 1:
            check_typed(args[0], value, key, finite)
            return
        errors = []
        for arg in args:
            try:
                check_typed(arg, value, key, finite)
                return
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0]
    if origin is typing.Literal:
        if not any(value == a and type(value) is type(a) for a in typing.get_args(tp)):
            raise ConfigError(
                f"{key} must be one of {list(typing.get_args(tp))}, got {shown(value)}"
            )
        return
    if origin in (tuple, list):
        if not isinstance(value, (tuple, list)):
            raise ConfigError(f"{key} must be a list, got {shown(value)}")
        args = typing.get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{key} must have {len(args)} items, got {len(value)}")
            for i, (a, v) in enumerate(zip(args, value, strict=True)):
                check_typed(a, v, f"{key}[{i}]")
        elif args:
            for i, v in enumerate(value):
                check_typed(args[0], v, f"{key}[{i}]")
        return
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key} must be a mapping, got {shown(value)}")
        return
    if tp is Path and not isinstance(value, (str, os.PathLike)):
        raise ConfigError(f"{key} must be a path, got {shown(value)}")
    if tp is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{key} must be true or false, got {shown(value)}")
    elif tp is int:
        if not _is_int(value):
            raise ConfigError(f"{key} must be an integer, got {shown(value)}")
        if finite:
            check_constraints(value, (), key, number=True, integer=True)
    elif tp is float:
        if not _is_real(value):
            raise ConfigError(f"{key} must be a number, got {shown(value)}")
        if finite:
            check_constraints(value, (), key, number=True)
    elif tp is str and not isinstance(value, str):
        raise ConfigError(f"{key} must be a string, got {shown(value)}")
    elif dataclasses.is_dataclass(tp) and not isinstance(value, tp):
        raise ConfigError(f"{key} must be a {tp.__name__}, got {shown(value)}")


_HINTS: dict[type, dict[str, Any]] = {}
_LABELS: dict[type, dict[str, str | None]] = {}


def field_hints(cls: type) -> dict[str, Any]:
    """A dataclass's resolved field types with their ``Annotated`` metadata (cached)."""
    hints = _HINTS.get(cls)
    if hints is None:
        every = typing.get_type_hints(cls, include_extras=True)
        hints = _HINTS[cls] = {f.name: every[f.name] for f in dataclasses.fields(cls)}
    return hints


def field_label(tp: Any) -> str | None:
    """The ``Label`` a field's annotation carries (also inside ``X | None``), if any."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        labels = [field_label(a) for a in typing.get_args(tp)]
        return next((t for t in labels if t), None)
    if typing.get_origin(tp) is Annotated:
        for m in _flat(typing.get_args(tp)[1:]):
            if isinstance(m, Label):
                return m.text
    return None


def check_fields(obj: Any, section: str = "") -> None:
    """Check every field of a dataclass instance against its declared type and constraints.

    Args:
        obj: the instance.
        section: the key path in front of each field's name in messages (``"grid"``).
    """
    prefix = f"{section}." if section else ""
    hints = field_hints(type(obj))
    labels = _LABELS.get(type(obj))
    if labels is None:
        labels = _LABELS[type(obj)] = {name: field_label(tp) for name, tp in hints.items()}
    for name, tp in hints.items():
        check_typed(tp, getattr(obj, name), labels[name] or f"{prefix}{name}")


def checked(section: str = "") -> Callable[[type[T]], type[T]]:
    """Class decorator: the dataclass checks its declared constraints whenever it is built.

    Put it below ``@dataclass`` (it runs first and gives the class the ``__post_init__`` the
    dataclass then calls); a ``__post_init__`` of the class itself runs after the check, for
    rules across fields.

    Example:
        >>> @dataclass(frozen=True)
        ... @checked("grid")
        ... class Grid:
        ...     cell_m: Annotated[float, Gt(0)] = 300.0
        >>> Grid(cell_m=-1.0)
        Traceback (most recent call last):
        skysense.core.errors.ConfigError: grid.cell_m must be > 0 and finite, got -1.0
    """

    def wrap(cls: type[T]) -> type[T]:
        if dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__}: put @checked below @dataclass, not above it")
        own = cls.__dict__.get("__post_init__")

        def __post_init__(self: Any) -> None:
            check_fields(self, section)
            if own is not None:
                own(self)

        __post_init__.__doc__ = own.__doc__ if own is not None else None
        cls.__post_init__ = __post_init__  # type: ignore[attr-defined]
        cls.__checked_section__ = section  # type: ignore[attr-defined]
        return cls

    return wrap
