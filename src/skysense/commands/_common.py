"""Helpers shared by the sub-commands: option parsing (and ``progress``, from core)."""

from __future__ import annotations

import re

import click

from skysense.core.progress import progress

__all__ = ["SIZE", "SizeType", "conf_option", "parse_size", "progress"]

#: ``--conf`` of the commands that segment with an ONNX model (run, demo).
conf_option = click.option(
    "--conf",
    type=click.FloatRange(0.0, 1.0),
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
            self.fail(exc.message, param, ctx)


SIZE = SizeType()
