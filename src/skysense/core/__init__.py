"""The leaf every subpackage builds on: errors, checks, the YAML config loader, optional imports."""

from skysense.core.checks import check_range, check_shape
from skysense.core.config import dump_config, load_config, parse_config
from skysense.core.errors import (
    ConfigError,
    DataError,
    ModelFormatError,
    ShapeError,
    SkysenseError,
)
from skysense.core.optional import require

__all__ = [
    "ConfigError",
    "DataError",
    "ModelFormatError",
    "ShapeError",
    "SkysenseError",
    "check_range",
    "check_shape",
    "dump_config",
    "load_config",
    "parse_config",
    "require",
]
