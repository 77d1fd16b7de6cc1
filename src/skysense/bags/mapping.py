"""The mapping file: custom message types and which of their fields are the pose.

An INS vendor's own message (``acme_msgs/msg/InsSolution``) carries lat/lon/alt and Euler
angles under its own names. The mapping file says where, and gives the type's .msg text when
the bag does not carry it (older sqlite3 bags)::

    types:
      acme_msgs/msg/InsSolution: acme/InsSolution.msg   # a path next to this file, or the text
    position: {topic: /acme/ins, lat: lat_deg, lon: lon_deg, alt: height_ellipsoid}
    attitude: {topic: /acme/ins, roll: att.roll, pitch: att.pitch, yaw: att.yaw, unit: deg}
    gimbal:   {topic: /gimbal/state, joints: [yaw_joint, pitch_joint, roll_joint]}

A role the file names replaces the command's topic option for it; the others keep theirs.
Unknown keys are errors with a "did you mean".
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path

from skysense.bags.roles import FIELD_SETS, ROLES, RoleSpec
from skysense.core.config import read_yaml
from skysense.core.errors import ConfigError

_COMMON = ("topic", "stamp", "unit")


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping file: message definitions (name -> .msg text) and role specs."""

    types: dict[str, str] = field(default_factory=dict)
    roles: dict[str, RoleSpec] = field(default_factory=dict)


def _unknown(key: str, allowed: tuple[str, ...], where: str, path: Path) -> ConfigError:
    near = difflib.get_close_matches(key, allowed, n=1)
    hint = f"; did you mean '{near[0]}'?" if near else f" (allowed: {', '.join(allowed)})"
    return ConfigError(f"{where}: unknown key '{key}'{hint}", path)


def _role(name: str, data: object, path: Path) -> RoleSpec:
    if not isinstance(data, dict):
        raise ConfigError(f"{name} must be a mapping with 'topic' and fields", path)
    sets = FIELD_SETS[name]
    allowed = _COMMON + tuple(k for s in sets for k in s)
    for key in data:
        if key not in allowed:
            raise _unknown(str(key), allowed, name, path)
    topic = data.get("topic")
    if not isinstance(topic, str) or not topic:
        raise ConfigError(f"{name}.topic must be a topic name", path)
    given = [s for s in sets if any(k in data for k in s)]
    if len(given) != 1 or not all(k in data for k in given[0]):
        choices = " or ".join("/".join(s) for s in sets)
        raise ConfigError(f"{name} needs exactly one complete field set: {choices}", path)
    unit = data.get("unit", "rad")
    if unit not in ("rad", "deg"):
        raise ConfigError(f"{name}.unit must be 'rad' or 'deg', got {unit!r}", path)
    stamp = data.get("stamp", "header")
    if not isinstance(stamp, str):
        raise ConfigError(f"{name}.stamp must be 'header', 'log' or a field path", path)
    if "joints" in data:
        joints = data["joints"]
        if not (
            isinstance(joints, list)
            and len(joints) == 3
            and all(isinstance(j, str) for j in joints)
        ):
            raise ConfigError(f"{name}.joints must be three joint names (pan, tilt, roll)", path)
        return RoleSpec(name, topic, {}, tuple(joints), unit, stamp, str(path))
    fields = {k: str(data[k]) for k in given[0]}
    return RoleSpec(name, topic, fields, unit=unit, stamp=stamp, source=str(path))


def load_mapping(path: str | Path) -> Mapping:
    """Read and check a mapping file.

    Raises:
        ConfigError: unreadable file, unknown key, incomplete field set, missing .msg file.
    """
    path = Path(path)
    data = read_yaml(path) or {}
    if not isinstance(data, dict):
        raise ConfigError("a mapping file must be a mapping (types, position, ...)", path)
    allowed = ("types", *ROLES)
    for key in data:
        if key not in allowed:
            raise _unknown(str(key), allowed, "mapping", path)
    types: dict[str, str] = {}
    for name, text in (data.get("types") or {}).items():
        if not isinstance(text, str) or "/msg/" not in str(name):
            raise ConfigError(f"types.{name}: expected 'pkg/msg/Name: FILE.msg or text'", path)
        src = path.parent / text
        if "\n" not in text and text.endswith(".msg"):
            if not src.is_file():
                raise ConfigError(f"types.{name}: message file {src} not found", path)
            text = src.read_text(encoding="utf-8")
        types[str(name)] = text
    roles = {name: _role(name, data[name], path) for name in ROLES if name in data}
    return Mapping(types, roles)
