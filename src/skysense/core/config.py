"""YAML configuration into frozen dataclasses, strictly.

Each subsystem has one dataclass; a YAML file loads into it with ``load_config``. An unknown
key is an error with "did you mean" suggestions, a wrong type is an error naming the key
path and the file, and values are parsed only with ``yaml.safe_load`` (never ``eval``).

Ranges are declared on the fields (``Annotated[float, Gt(0)]``, see ``core.checks``) and
checked here as each value is read, so the message names the file and the full key path:
``<file>: grid.cell_m must be > 0 and finite, got inf``. Every float must be finite unless
its field carries ``AllowInf``; bool is never taken for a number. An empty file is an error.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml

from skysense.core.checks import check_constraints, shown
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
    except ValueError as exc:  # a value YAML cannot build: a 5000-digit int, a 13th month
        reason = str(exc).split(":")[0].split(";")[0]
        raise ConfigError(f"invalid YAML value ({reason})", p) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{where}invalid YAML ({problem})", p) from exc


def load_config(
    path: str | Path,
    cls: type[T],
    overrides: dict[str, Any] | None = None,
    empty_hint: str = "",
) -> T:
    """Load a YAML file into the dataclass ``cls``.

    Args:
        path: the YAML file.
        cls: a dataclass whose fields all have defaults or appear in the file.
        overrides: values applied on top of the file, dotted keys allowed (``"grid.cell_m"``).
        empty_hint: what the message for an empty file suggests instead (``"or use the paper
            config: --config paper"``).

    Raises:
        ConfigError: unreadable or empty file, unknown key, wrong type, a value out of its
            declared range, or a missing required key; the message names the key and the file.
    """
    data = read_yaml(path)
    if data is None or data == {}:
        # a file with nothing in it is a mistake (a wrong path, a truncated copy), not a
        # request for the built-in defaults
        hint = f", {empty_hint}" if empty_hint else ""
        raise ConfigError(f"empty config file (give at least one key{hint})", path)
    return parse_config(data, cls, source=str(path), overrides=overrides)


def parse_config(
    data: Any,
    cls: type[T],
    source: str = "<config>",
    overrides: dict[str, Any] | None = None,
) -> T:
    """Build the dataclass ``cls`` from a mapping, checking keys and types (see load_config)."""
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping at the top level, got {shown(data)}", source)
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
    hints = typing.get_type_hints(cls, include_extras=True)
    for key in data:
        if key not in fields:
            near = difflib.get_close_matches(str(key), list(fields), n=3)
            hint = f"; did you mean {', '.join(repr(n) for n in near)}?" if near else ""
            allowed = ", ".join(fields)
            name = shown(key) if not isinstance(key, str) or not key.isprintable() else key
            raise ConfigError(f"unknown key '{prefix}{name}'{hint} (allowed: {allowed})", source)
    kwargs = {}
    for name, field in fields.items():
        if name in data:
            kwargs[name] = _coerce(hints[name], data[name], source, f"{prefix}{name}")
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing required key '{prefix}{name}'", source)
    try:
        return cls(**kwargs)
    except ConfigError as exc:  # a rule across fields (__post_init__)
        if exc.path is not None:
            raise
        message = exc.message
        if prefix and not message.startswith(where):  # say which item of a list it is
            message = f"{where}: {message}"
        raise ConfigError(message, source) from None
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: {exc}", source) from exc


def _type_name(tp: Any) -> str:
    if typing.get_origin(tp) is Annotated:
        return _type_name(typing.get_args(tp)[0])
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in typing.get_args(tp))
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(  # noqa: C901
    tp: Any, value: Any, source: str, key: str, finite: bool = True
) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin is Annotated:
        base, meta = args[0], args[1:]
        # a number's finiteness is said together with its range ("> 0 and finite")
        out = _coerce(base, value, source, key, finite=base not in (int, float))
        if out is not None:
            try:
                check_constraints(
                    out, meta, key, number=base in (int, float), integer=base is int
                )
            except ConfigError as exc:
                raise ConfigError(exc.message, source) from None
        return out
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        arms = [a for a in args if a is not type(None)]
        if len(arms) == 1:  # Optional[X]: X's own message (its range, its type)
            return _coerce(arms[0], value, source, key, finite)
        for arg in arms:
            try:
                return _coerce(arg, value, source, key, finite)
            except ConfigError:
                pass
        raise ConfigError(f"{key} must be {_type_name(tp)}, got {shown(value)}", source)
    if origin is typing.Literal:
        if not any(value == a and type(value) is type(a) for a in args):
            raise ConfigError(f"{key} must be one of {list(args)}, got {shown(value)}", source)
        return value
    if dataclasses.is_dataclass(tp):
        return _build(tp, value if value is not None else {}, source, f"{key}.")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {shown(value)}", source)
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
            raise ConfigError(f"{key} must be a mapping, got {shown(value)}", source)
        vt = args[1] if len(args) == 2 else Any
        return {k: _coerce(vt, v, source, f"{key}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {shown(value)}", source)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} must be a number, got {shown(value)}", source)
        try:
            out = float(value)
        except OverflowError:  # an int beyond any float
            out = math.inf
        if finite and not math.isfinite(out):
            raise ConfigError(f"{key} must be a finite number, got {shown(value)}", source)
        return out
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key} must be an integer, got {shown(value)}", source)
        if finite:
            try:
                check_constraints(value, (), key, number=True, integer=True)  # within int64
            except ConfigError as exc:
                raise ConfigError(exc.message, source) from None
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key} must be a string, got {shown(value)}", source)
        return value
    if tp is Path:
        if not isinstance(value, str):
            raise ConfigError(f"{key} must be a path string, got {shown(value)}", source)
        return Path(value)
    return value
