"""The bag's ``metadata.yaml``: its YAML, and the ``skysense`` block an export left in it.

Every value an import takes from the block (the time origin, the recorded clip header's
frame rate, lever arm, camera, origin and optional keys, the truth, the conventions, the topic
names) is checked here, by clip.yaml's own rules where it is a clip.yaml key, so that a
hand-edited or corrupt block is one line naming ``BAG/metadata.yaml`` and the key, never a
ValueError deep in the import.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from skysense.bags.conventions import Conventions
from skysense.core.errors import ConfigError, DataError
from skysense.core.problems import Problems
from skysense.core.yamlsafe import safe_load_bounded
from skysense.formats.clip_yaml import (
    check_lever_arm,
    check_optional_keys,
    is_number,
    parse_camera,
    parse_origin,
    parse_truth,
)

META_FILE = "metadata.yaml"
#: ROS 2 stores stamps as signed 64-bit nanoseconds
MAX_STAMP_NS = 2**63 - 1


def metadata_file(bag: str | Path) -> Path:
    """``BAG/metadata.yaml`` of a rosbag2 folder; the file itself for a .db3, .mcap or .bag."""
    bag = Path(bag)
    return bag / META_FILE if bag.is_dir() else bag


def check_metadata_yaml(bag: str | Path) -> None:
    """Parse a rosbag2 folder's metadata.yaml before rosbags does, for a one-line message.

    rosbags pastes the parser's whole context (eight lines) into its error; this says
    ``not valid YAML: <problem> at line L column C``. Aliases are refused beyond
    ``core.yamlsafe``'s budget. A file that is not there is left to the caller.

    Raises:
        DataError: naming ``BAG/metadata.yaml``.
    """
    path = Path(bag) / META_FILE
    if not path.is_file():
        return
    try:
        safe_load_bounded(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"cannot read: {exc}", path) from None
    except ConfigError as exc:  # an alias bomb
        raise DataError(exc.message, path) from None
    except RecursionError:
        raise DataError("not valid YAML: nested too deeply", path) from None
    except yaml.YAMLError as exc:
        raise DataError(f"not valid YAML: {yaml_problem(exc)}", path) from None


def yaml_problem(exc: yaml.YAMLError) -> str:
    """``<problem> at line L column C`` (1-based) of a PyYAML error, on one line."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["invalid"])[0]
    where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}"


def _fail(where: Path, key: str, text: str) -> DataError:
    return DataError(f"custom_data skysense.{key} {text}", where)


def check_metadata(block: dict, bag: str | Path) -> dict:
    """Check the values of a bag's ``skysense`` block; returns it unchanged.

    Args:
        block: the parsed block (``format: skysense-bag/1``).
        bag: the bag, named in the message.

    Raises:
        DataError: the first bad key, naming ``BAG/metadata.yaml`` and ``skysense.KEY``.
    """
    where = metadata_file(bag)
    if "time_origin_ns" in block:
        ns = block["time_origin_ns"]
        if isinstance(ns, bool) or not isinstance(ns, int) or not 0 <= ns <= MAX_STAMP_NS:
            raise _fail(where, "time_origin_ns",
                        f"must be a whole number of ns in [0, 2^63), got {ns!r:.40}")
    _check_clip(block.get("clip"), where)
    truth = block.get("truth")
    if truth is not None:
        if not isinstance(truth, list):
            raise _fail(where, "truth", f"must be a list of clouds, got {truth!r:.40}")
        probs = Problems()
        parse_truth({"clouds": truth}, where, probs)
        if probs:  # "clouds[0].size_ned must be ..." -> "skysense.truth[0].size_ned must be ..."
            raise DataError(
                f"custom_data skysense.truth{probs[0].message.removeprefix('clouds')}", where
            )
    conv = block.get("conventions")
    if conv is not None:
        try:
            if not isinstance(conv, str):
                raise ConfigError("not text")
            Conventions.parse(conv)
        except ConfigError:
            raise _fail(where, "conventions", f"must be WORLD/BODY (ned or enu / frd or flu), "
                        f"got {conv!r:.40}") from None
    topics = block.get("topics")
    if topics is not None and not (
        isinstance(topics, dict)
        and all(isinstance(k, str) and isinstance(v, str) for k, v in topics.items())
    ):
        raise _fail(where, "topics", f"must map roles to topic names, got {topics!r:.60}")
    return block


def _check_clip(clip: object, where: Path) -> None:
    """The recorded clip header: the keys an import uses or copies into the new clip.yaml."""
    if clip is None:
        return
    if not isinstance(clip, dict):
        raise _fail(where, "clip", f"must be a mapping (a clip.yaml), got {clip!r:.40}")
    probs = Problems()
    if "fps" in clip and not (is_number(clip["fps"]) and clip["fps"] > 0):
        probs.add(where, f"fps must be a positive number, got {clip['fps']!r:.40}")
    if "lever_arm_body" in clip:
        check_lever_arm(clip["lever_arm_body"], where, probs)
    if "camera" in clip:
        parse_camera(clip["camera"], where, probs)
    if "origin" in clip:
        parse_origin(clip["origin"], where, probs)
    check_optional_keys(clip, where, probs)
    if probs:
        raise DataError(f"custom_data skysense.clip.{probs[0].message}", where)
