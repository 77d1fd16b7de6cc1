"""Helpers shared by the sub-commands: option parsing (and ``progress``, from core).

Every number an option takes is checked here, once, for type, finiteness and range: click's
own ``float`` accepts ``inf`` and ``nan``, and its ``FloatRange`` lets ``nan`` through (every
comparison with it is false). A bad value is a usage error (exit 2), one line naming the
option: ``error: --baseline-m must be a finite number > 0, got inf``.
"""

from __future__ import annotations

import math
import re

import click

from skysense.core.progress import progress

__all__ = [
    "COUNT",
    "FRACTION",
    "FRACTION_OPEN",
    "GEO_POINT",
    "IMGSZ",
    "IOU",
    "NON_NEGATIVE",
    "POSITIVE",
    "SEED",
    "SIZE",
    "THREADS",
    "VECTOR3",
    "FiniteFloat",
    "GeoPoint",
    "OptionInt",
    "OptionValueError",
    "SizeType",
    "Vector3",
    "conf_option",
    "parse_size",
    "progress",
]


class OptionValueError(click.BadParameter):
    """A bad option value: a usage error (exit 2) shown as one line that names the option,
    ``error: --baseline-m must be a finite number > 0, got inf`` (not click's four lines)."""

    def format_message(self) -> str:
        return self.message

    def show(self, file: object = None) -> None:
        click.echo(f"error: {self.format_message()}", file=file, err=True)  # type: ignore[arg-type]


def _option_name(param: click.Parameter | None) -> str:
    """``--baseline-m`` (the longest spelling), or an argument's name."""
    if param is None:
        return "value"
    if isinstance(param, click.Option) and param.opts:
        return max(param.opts, key=len)
    return param.human_readable_name


def _fail(param: click.Parameter | None, ctx: click.Context | None, text: str) -> None:
    raise OptionValueError(f"{_option_name(param)} {text}", ctx=ctx, param=param)


def _bounds_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    lo, hi = (f"{v:g}" if isinstance(v, float) else v for v in (low, high))
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{lo}, {hi}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {lo}"
    if high is not None:
        return f"{'<' if high_open else '<='} {hi}"
    return ""


class FiniteFloat(click.ParamType):
    """A finite number, optionally within bounds (open or closed at either end)."""

    name = "NUMBER"

    def __init__(
        self,
        low: float | None = None,
        high: float | None = None,
        *,
        low_open: bool = False,
        high_open: bool = False,
    ) -> None:
        self.low, self.high, self.low_open, self.high_open = low, high, low_open, high_open
        bounds = _bounds_text(low, high, low_open, high_open)
        self.wanted = f"a finite number {bounds}".strip()

    def inside(self, v: float) -> bool:
        """Whether the finite ``v`` lies within the bounds."""
        lo, hi = self.low, self.high
        return (
            (lo is None or v > lo or (v == lo and not self.low_open))
            and (hi is None or v < hi or (v == hi and not self.high_open))
        )

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> float:
        try:
            v = math.nan if isinstance(value, bool) else float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError, OverflowError):
            _fail(param, ctx, f"must be {self.wanted}, got {str(value)[:40]!r}")
        if not (math.isfinite(v) and self.inside(v)):
            _fail(param, ctx, f"must be {self.wanted}, got {str(value)[:40]}")
        return v


class OptionInt(click.ParamType):
    """A whole number within bounds (both closed); ``1.5``, ``inf`` and ``nan`` are refused."""

    name = "INTEGER"

    def __init__(self, low: int | None = None, high: int | None = None) -> None:
        self.low, self.high = low, high
        self.wanted = f"a whole number {_bounds_text(low, high, False, False)}".strip()

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> int:
        if isinstance(value, int) and not isinstance(value, bool):
            v = value
        else:
            text = str(value).strip()
            if not re.fullmatch(r"[+-]?\d{1,30}", text):
                _fail(param, ctx, f"must be {self.wanted}, got {text[:40]!r}")
            v = int(text)
        if (self.low is not None and v < self.low) or (self.high is not None and v > self.high):
            _fail(param, ctx, f"must be {self.wanted}, got {v}")
        return v


class Vector3(click.ParamType):
    """Three finite numbers ``x,y,z``, each within ``±limit`` or its own ``bounds``.

    Args:
        limit: the largest magnitude of each value (None: any finite value).
        bounds: (low, high) of each of the three values, instead of ``limit``.
        names: what the three values are, for the message (``LAT,LON,ALT``).
    """

    name = "X,Y,Z"

    def __init__(
        self,
        limit: float | None = None,
        bounds: tuple[tuple[float, float], ...] | None = None,
        names: str = "X,Y,Z",
    ) -> None:
        self.bounds = bounds or ((((-limit, limit),) * 3) if limit is not None else None)
        self.name = names

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[float, float, float]:
        parts = value if isinstance(value, tuple) else tuple(str(value).split(","))
        try:
            vec = tuple(float(v) for v in parts)
        except (TypeError, ValueError):
            vec = ()
        shown = ",".join(str(v) for v in parts)[:60]
        if len(vec) != 3 or not all(math.isfinite(v) for v in vec):
            _fail(param, ctx, f"must be three finite numbers {self.name}, got {shown!r}")
        for axis, v, (lo, hi) in zip(self.name.split(","), vec, self.bounds or (), strict=False):
            if not lo <= v <= hi:
                _fail(param, ctx, f"{axis} must be in [{lo:g}, {hi:g}], got {v:g}")
        return vec  # type: ignore[return-value]


#: a finite number > 0 (a distance, a speed, a rate, a tolerance)
POSITIVE = FiniteFloat(0.0, low_open=True)
#: a finite number >= 0
NON_NEGATIVE = FiniteFloat(0.0)
#: a share or a threshold in [0, 1]
FRACTION = FiniteFloat(0.0, 1.0)
#: a share in [0, 1) (a validation share, a threshold that must leave something)
FRACTION_OPEN = FiniteFloat(0.0, 1.0, high_open=True)
#: an IoU threshold in (0, 1]
IOU = FiniteFloat(0.0, 1.0, low_open=True)
#: a network input size, px (a multiple of 32 where the model needs it: checked there)
IMGSZ = OptionInt(32)
#: a count of at least one (images, frames, copies, detections)
COUNT = OptionInt(1)
#: a seed: numpy's generators refuse a negative one; 32 bits suit every consumer
SEED = OptionInt(0, 2**32 - 1)
#: onnxruntime / OpenCV threads
THREADS = OptionInt(1, 1024)
#: three finite numbers x,y,z
VECTOR3 = Vector3()


class GeoPoint(Vector3):
    """A WGS84 position ``LAT,LON,ALT`` (deg, deg, m) within clip.yaml's origin ranges."""

    def __init__(self) -> None:
        super().__init__(names="LAT,LON,ALT")

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[float, float, float]:
        # imported here: skysense.formats pulls in OpenCV, too slow for every command's start
        from skysense.formats.ranges import ALT_RANGE_M, LAT_RANGE_DEG, LON_RANGE_DEG

        self.bounds = (LAT_RANGE_DEG, LON_RANGE_DEG, ALT_RANGE_M)
        return super().convert(value, param, ctx)


#: a WGS84 position: latitude, longitude (deg), ellipsoidal height (m), as clip.yaml's origin
GEO_POINT = GeoPoint()

#: ``--conf`` of the commands that segment with an ONNX model (run, demo).
conf_option = click.option(
    "--conf",
    type=FRACTION,
    default=None,
    help="Segmentation confidence threshold (default: the model's own, metadata 'conf'; "
    "0.25 for a model without one).",
)


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``"800x600"`` into (width, height); a bad value is a click usage error."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text or "")
    if not m or int(m.group(1)) < 16 or int(m.group(2)) < 16:
        raise click.BadParameter(f"expected WIDTHxHEIGHT with both at least 16, got {text!r}")
    return int(m.group(1)), int(m.group(2))


class SizeType(click.ParamType):
    """A click parameter type for ``WIDTHxHEIGHT``."""

    name = "WxH"

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> tuple[int, int]:
        if isinstance(value, tuple):
            return value  # type: ignore[return-value]
        try:
            return parse_size(str(value))
        except click.BadParameter as exc:
            _fail(param, ctx, f"must be {exc.message.removeprefix('expected ')}")
            raise  # unreachable: _fail raises


SIZE = SizeType()
