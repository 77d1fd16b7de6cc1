"""Opening bags for reading and writing them aside, with skysense's own metadata.

A bag is written as a rosbag2 folder (metadata.yaml and one sqlite3 or MCAP file) under a
hidden name next to its target and swapped in (``core.files.swap_in``) when it is complete,
so no reader and no ``ros2 bag play`` ever sees half a bag. What a clip holds and ROS has no
message for (origin, lever arm, truth, the conventions used) travels as YAML
in the bag's ``custom_data`` under ``skysense``, so clip → bag → clip loses nothing.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import yaml

from skysense.bags.metadata import check_metadata, check_metadata_yaml
from skysense.core.errors import ConfigError, DataError
from skysense.core.files import aside_path, swap_in, writing
from skysense.core.yamlsafe import safe_load_bounded

META_KEY = "skysense"
BAG_FORMAT = "skysense-bag/1"
STORAGES = ("sqlite3", "mcap")


def open_bag(path: Path, typestore: Any) -> Any:
    """An open rosbags AnyReader on a rosbag2 folder, a .db3 / .mcap file or a ROS 1 .bag.

    Args:
        typestore: used for bags that carry no message definitions (older sqlite3 bags).

    Raises:
        DataError: missing, or not a bag rosbags can read.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(path)
    if not path.exists():
        raise DataError("bag not found", path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise DataError("not a rosbag2 folder (no metadata.yaml)", path)
    if path.is_dir():
        check_metadata_yaml(path)
    try:
        reader = AnyReader([path], default_typestore=typestore)
        reader.open()
    except (AnyReaderError, FileNotFoundError, OSError, ValueError, KeyError) as exc:
        # rosbags' messages may carry a parser's context over several lines: keep the first
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DataError(f"not a readable ROS bag ({first})", path) from exc
    return reader


def skysense_metadata(reader: Any, bag: str | Path | None = None) -> dict:
    """The ``skysense`` block a skysense export left in the bag's custom_data ({} if none).

    With ``bag``, every value an import reads from it is checked (``bags.metadata``).

    Raises:
        DataError: with ``bag``, a bad value, naming BAG/metadata.yaml and the key.
    """
    for sub in getattr(reader, "readers", []):
        meta = getattr(getattr(sub, "storage", None), "metadata", None)
        custom = getattr(meta, "custom", None) or {}
        if META_KEY in custom:
            try:
                data = safe_load_bounded(str(custom[META_KEY]))
            except (yaml.YAMLError, ConfigError, RecursionError):
                return {}
            if not (isinstance(data, dict) and data.get("format") == BAG_FORMAT):
                return {}
            return data if bag is None else check_metadata(data, bag)
    return {}


@contextmanager
def bag_writer(out: Path, storage: str = "sqlite3", replace: bool = False) -> Iterator[Any]:
    """A rosbags Writer on a hidden folder next to ``out``, renamed to ``out`` on success.

    Args:
        out: the bag folder to create.
        storage: ``sqlite3`` (every ROS 2 distribution reads it) or ``mcap``.
        replace: an existing bag at ``out`` (a folder with metadata.yaml) is replaced;
            anything else there is refused either way.

    Raises:
        DataError: ``out`` exists (and may not or cannot be replaced).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    out = Path(out)
    check_bag_target(out, replace)
    if storage not in STORAGES:
        raise DataError(f"storage must be one of {STORAGES}, got {storage!r}", out)
    # the writer names its storage file after its folder: stage as ASIDE/NAME, not as ASIDE
    aside = aside_path(out, ".partial")
    tmp = aside / out.name
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    earlier = out if out.exists() else None  # check_bag_target let only a bag through
    with writing(out, aside, kept=earlier, what="bag"):  # sqlite's "disk is full" too
        out.parent.mkdir(parents=True, exist_ok=True)
        aside.mkdir()
        writer = Writer(tmp, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        try:
            writer.open()
            yield writer
            writer.close()
            check_bag_target(out, replace)
            swap_in(tmp, out)
        except BaseException:
            with suppress(Exception):  # a full disk can fail the rollback too; keep the cause
                writer.abort()
            raise
        finally:
            shutil.rmtree(aside, ignore_errors=True)


def check_bag_target(out: Path, replace: bool) -> None:
    """Refuse to write a bag where one exists (unless ``replace``) or something else lies.

    Raises:
        DataError: naming ``out`` and what to do.
    """
    out = Path(out)
    if not out.exists():
        return
    if not replace:
        raise DataError("exists already; choose another --out or remove it first", out)
    if not (out.is_dir() and (out / "metadata.yaml").is_file()):
        raise DataError("exists and is not a rosbag2 folder; choose another path", out)


def write_metadata(writer: Any, block: dict) -> None:
    """Store ``block`` (plain YAML data) as the bag's ``skysense`` custom_data."""
    writer.set_custom_data(
        META_KEY, yaml.safe_dump({"format": BAG_FORMAT, **block}, sort_keys=False)
    )
