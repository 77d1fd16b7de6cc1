"""YAML configuration into frozen dataclasses, strictly.

Each subsystem has one dataclass; a YAML file loads into it with ``load_config``. An unknown
key is an error with "did you mean" suggestions, a wrong type is an error naming the key
path and the file, and values are parsed only with ``yaml.safe_load`` (never ``eval``).
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from skysense.core.errors import ConfigError
from skysense.core.yamlsafe import safe_load_bounded

T = TypeVar("T")


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file with ``safe_load`` (aliases on a budget: ``core.yamlsafe``); a missing
    or malformed file, or an alias bomb, is a ConfigError."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("file not found", p)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", p) from exc
    try:
        return safe_load_bounded(text)
    except ConfigError as exc:  # an alias bomb
        raise ConfigError(exc.message, p) from None
    except RecursionError:
        raise ConfigError("YAML nested too deeply", p) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{where}invalid YAML ({problem})", p) from exc


def load_config(path: str | Path, cls: type[T], overrides: dict[str, Any] | None = None) -> T:
    """Load a YAML file into the dataclass ``cls``.

    Args:
        path: the YAML file.
        cls: a dataclass whose fields all have defaults or appear in the file.
        overrides: values applied on top of the file, dotted keys allowed (``"grid.cell_m"``).

    Raises:
        ConfigError: unreadable file, unknown key, wrong type or missing required key; the
            message names the key and the file.
    """
    data = read_yaml(path)
    if data is None:
        data = {}
    return parse_config(data, cls, source=str(path), overrides=overrides)


def parse_config(
    data: Any,
    cls: type[T],
    source: str = "<config>",
    overrides: dict[str, Any] | None = None,
) -> T:
    """Build the dataclass ``cls`` from a mapping, checking keys and types (see load_config)."""
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping at the top level, got {type(data).__name__}", source)
    data = dict(data)
    for dotted, value in (overrides or {}).items():
        _set_dotted(data, dotted.split("."), value)
    return _build(cls, data, source, prefix="")


def dump_config(obj: Any) -> str:
    """The YAML text of a config dataclass (what runs write next to their outputs)."""
    return yaml.safe_dump(to_plain(obj), sort_keys=False)


def to_plain(obj: Any) -> Any:
    """A dataclass tree as plain dicts, lists and scalars."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _set_dotted(data: dict, keys: list[str], value: Any) -> None:
    for key in keys[:-1]:
        nxt = data.get(key)
        if not isinstance(nxt, dict):
            nxt = {}
        data[key] = nxt = dict(nxt)
        data = nxt
    data[keys[-1]] = value


def _build(cls: type, data: Any, source: str, prefix: str) -> Any:
    where = prefix.rstrip(".") or "top level"
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}", source)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for key in data:
        if key not in fields:
            near = difflib.get_close_matches(str(key), list(fields), n=3)
            hint = f"; did you mean {', '.join(repr(n) for n in near)}?" if near else ""
            allowed = ", ".join(fields)
            raise ConfigError(f"unknown key '{prefix}{key}'{hint} (allowed: {allowed})", source)
    kwargs = {}
    for name, field in fields.items():
        if name in data:
            kwargs[name] = _coerce(hints[name], data[name], source, f"{prefix}{name}")
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing required key '{prefix}{name}'", source)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        if isinstance(exc, ConfigError):
            raise ConfigError(exc.message, source) from exc
        raise ConfigError(f"{where}: {exc}", source) from exc


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(tp: Any, value: Any, source: str, key: str) -> Any:  # noqa: C901
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, source, key)
            except ConfigError as exc:
                errors.append(exc)
        raise ConfigError(f"'{key}' must be {_type_name(tp)}, got {value!r}", source)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"'{key}' must be one of {list(args)}, got {value!r}", source)
        return value
    if dataclasses.is_dataclass(tp):
        return _build(tp, value if value is not None else {}, source, f"{key}.")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"'{key}' must be a list, got {value!r}", source)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"'{key}' must have {len(args)} items, got {len(value)}", source)
            pairs = enumerate(zip(args, value, strict=True))
            return tuple(_coerce(a, v, source, f"{key}[{i}]") for i, (a, v) in pairs)
        item = args[0] if args else Any
        out = [_coerce(item, v, source, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"'{key}' must be a mapping, got {value!r}", source)
        vt = args[1] if len(args) == 2 else Any
        return {k: _coerce(vt, v, source, f"{key}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"'{key}' must be true or false, got {value!r}", source)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"'{key}' must be a number, got {value!r}", source)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"'{key}' must be an integer, got {value!r}", source)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"'{key}' must be a string, got {value!r}", source)
        return value
    if tp is Path:
        if not isinstance(value, str):
            raise ConfigError(f"'{key}' must be a path string, got {value!r}", source)
        return Path(value)
    return value
