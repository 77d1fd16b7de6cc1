"""Ultralytics dataset yamls (``mladc.yaml``, ``dataset.yaml``, ``data.yaml``), read strictly.

Keys used: ``path`` (the dataset root; relative to the yaml's folder, or absolute),
``train`` / ``val`` / ``test`` (a folder, a ``.txt`` list of images, or a list of those,
relative to ``path``), ``names`` (a list of strings or a mapping ``0..n-1 -> string``),
``nc`` (optional, must equal the number of names), ``channels`` (optional, 1 or 3),
``cloud_value`` and ``ignore_value`` (optional mask values, integers 0..65535 and not equal:
which value is cloud, instead of "nonzero is cloud", and which counts in no metric). Other
keys (``download`` ...) are ignored, as Ultralytics does, unless they look like a misspelt
key of ours (``trian:``): that is an error with "did you mean", since a misspelt split
would otherwise be silently empty.

One deliberate leniency, so the published MLAD-C yaml reads unchanged wherever the dataset
was unpacked: when ``path`` does not exist (an absolute path on the authors' machine) but a
split entry exists relative to the yaml's own folder, that one is used and a note says so.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from skysense.core.errors import ConfigError, DataError
from skysense.core.yamlsafe import safe_load_bounded

#: the yaml names looked for at a dataset root, in this order.
YAML_NAMES = ("mladc.yaml", "dataset.yaml", "data.yaml")
SPLIT_KEYS = ("train", "val", "test")
MASK_VALUE_KEYS = ("cloud_value", "ignore_value")
KNOWN_KEYS = ("path", *SPLIT_KEYS, "names", "nc", "channels", *MASK_VALUE_KEYS)
MAX_MASK_VALUE = 65535  #: a 16-bit mask's largest value
_NOT_DATASET_YAMLS = ("clip.yaml", "truth.yaml")


@dataclass(frozen=True)
class DatasetYaml:
    """A parsed dataset yaml.

    Attributes:
        file: the yaml file.
        root: the resolved ``path`` (the yaml's folder when absent).
        splits: split name -> its entries, resolved to absolute paths (they may not exist;
            the dataset check reports those).
        names: the class names, index = class id.
        channels: the declared channel count, or None.
        notes: remarks for the user (fallbacks taken).
        cloud_value: the mask value that is cloud (None: nonzero is cloud).
        ignore_value: the mask value that counts in no metric (None: none).
    """

    file: Path
    root: Path
    splits: dict[str, list[Path]]
    names: tuple[str, ...]
    channels: int | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    cloud_value: int | None = None
    ignore_value: int | None = None


def find_dataset_yaml(root: Path) -> Path | None:
    """The dataset yaml at a folder's top level, or None.

    Raises:
        DataError: several candidate yamls and none of the standard names.
    """
    for name in YAML_NAMES:
        if (root / name).is_file():
            return root / name
    others = sorted(
        p
        for p in root.iterdir()
        if p.suffix.lower() in (".yaml", ".yml")
        and p.name not in _NOT_DATASET_YAMLS
        and p.is_file()
    )
    if len(others) > 1:
        raise DataError(
            f"several yaml files ({', '.join(p.name for p in others)}); "
            "pass the dataset yaml itself",
            root,
        )
    return others[0] if others else None


def _parse_names(data: dict, path: Path) -> tuple[str, ...]:
    names = data.get("names")
    nc = data.get("nc")
    if nc is not None and (isinstance(nc, bool) or not isinstance(nc, int) or nc < 1):
        raise DataError(f"nc must be a positive integer, got {nc!r}", path)
    if names is None:
        if nc is None:
            raise DataError("names missing (e.g. names: {0: cloud})", path)
        return tuple(str(i) for i in range(nc))
    if isinstance(names, list):
        items = list(names)
    elif isinstance(names, dict):
        keys = list(names)
        if not all(isinstance(k, int) and not isinstance(k, bool) for k in keys):
            raise DataError(f"names keys must be class ids 0..n-1, got {keys[:5]!r}", path)
        if sorted(keys) != list(range(len(keys))):
            raise DataError(
                f"names keys must be 0..{len(keys) - 1} without gaps, got {sorted(keys)[:10]}", path
            )
        items = [names[k] for k in range(len(keys))]
    else:
        raise DataError(
            f"names must be a list or a mapping of class id to name, got {names!r:.60}", path
        )
    if not items:
        raise DataError("names is empty", path)
    for i, n in enumerate(items):
        if not isinstance(n, str) or not n.strip():
            raise DataError(f"names[{i}] must be a non-empty string, got {n!r:.40}", path)
    if nc is not None and nc != len(items):
        raise DataError(f"nc is {nc} but names has {len(items)} entries", path)
    return tuple(items)


def _resolve_entries(
    value: object, key: str, root: Path, yaml_dir: Path, path: Path, notes: list[str]
) -> list[Path]:
    if value is None:
        return []
    raw = value if isinstance(value, list) else [value]
    if not raw or not all(isinstance(v, str) and v.strip() for v in raw):
        raise DataError(f"{key} must be a path or a list of paths, got {value!r:.60}", path)
    out = []
    for v in raw:
        p = Path(v.strip()).expanduser()
        if p.is_absolute():
            out.append(p)
            continue
        cand = root / p
        if not cand.exists() and not root.exists() and (yaml_dir / p).exists():
            notes.append(f"path {root} does not exist; {key} read from the yaml's folder")
            cand = yaml_dir / p
        out.append(cand)
    return out


def check_mask_values(
    cloud_value: object, ignore_value: object, path: Path | None = None
) -> tuple[int | None, int | None]:
    """Validate ``cloud_value`` / ``ignore_value`` (from a yaml, or passed by a caller).

    Returns:
        The two values (None where not given).

    Raises:
        DataError: a value that is not an integer in 0..65535, or both equal (a pixel cannot
            be cloud and ignored); the message names the key, and ``path`` when given.
    """
    for key, v in zip(MASK_VALUE_KEYS, (cloud_value, ignore_value), strict=True):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_MASK_VALUE:
            raise DataError(f"{key} must be an integer in 0..{MAX_MASK_VALUE}, got {v!r:.40}", path)
    if cloud_value is not None and cloud_value == ignore_value:
        raise DataError(f"cloud_value and ignore_value are both {cloud_value}; a pixel cannot "
                        "be cloud and ignored", path)
    return cloud_value, ignore_value  # type: ignore[return-value]


def _misspelt_keys(data: dict, path: Path) -> None:
    """Refuse a key that is not ours but close to one of ours (a typo, not a foreign key)."""
    for key in data:
        if str(key) in KNOWN_KEYS:
            continue
        near = difflib.get_close_matches(str(key), KNOWN_KEYS, n=1, cutoff=0.7)
        if near:
            raise DataError(f"unknown key '{key}', did you mean '{near[0]}'?", path)


def parse_dataset_yaml(text: str, path: str | Path) -> DatasetYaml:
    """Parse dataset-yaml text (see the module docstring).

    Raises:
        DataError: invalid YAML, not a mapping, bad names/nc/channels/cloud_value/ignore_value
            or split entries, or no ``train`` / ``val`` entry at all; the message names the
            key and the file.
    """
    path = Path(path)
    try:
        data = safe_load_bounded(text)
    except ConfigError as exc:  # an alias bomb
        raise DataError(exc.message, path) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DataError(f"{where}invalid YAML ({problem})", path) from exc
    except (ValueError, TypeError, RecursionError) as exc:  # e.g. a timestamp out of range
        raise DataError(f"invalid YAML ({type(exc).__name__}: {exc})", path) from exc
    if not isinstance(data, dict):
        raise DataError(f"a dataset yaml must be a mapping, got {type(data).__name__}", path)
    _misspelt_keys(data, path)
    names = _parse_names(data, path)
    yaml_dir = path.parent.absolute()
    base = data.get("path")
    if base is not None and (not isinstance(base, str) or not base.strip()):
        raise DataError(f"path must be a folder path, got {base!r:.60}", path)
    root = yaml_dir if base is None else Path(base.strip()).expanduser()
    if not root.is_absolute():
        root = yaml_dir / root
    channels = data.get("channels")
    if channels is not None and (
        isinstance(channels, bool) or not isinstance(channels, int) or channels not in (1, 3)
    ):
        raise DataError(f"channels must be 1 or 3, got {channels!r:.40}", path)
    cloud_value, ignore_value = check_mask_values(
        data.get("cloud_value"), data.get("ignore_value"), path
    )
    notes: list[str] = []
    splits = {k: _resolve_entries(data.get(k), k, root, yaml_dir, path, notes) for k in SPLIT_KEYS}
    if not splits["train"] and not splits["val"]:
        raise DataError("neither train nor val is given (e.g. train: train/images)", path)
    return DatasetYaml(
        file=path,
        root=root,
        splits=splits,
        names=names,
        channels=channels,
        notes=tuple(dict.fromkeys(notes)),
        cloud_value=cloud_value,
        ignore_value=ignore_value,
    )


def read_dataset_yaml(path: str | Path) -> DatasetYaml:
    """Read and parse a dataset yaml file (raises DataError naming the file)."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError as exc:
        raise DataError("dataset yaml not found", path) from exc
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from exc
    except UnicodeDecodeError as exc:
        raise DataError("not a UTF-8 text file", path) from exc
    return parse_dataset_yaml(text, path)
