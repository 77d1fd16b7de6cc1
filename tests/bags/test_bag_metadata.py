"""Issue 25 parts 3b and 4c: a bag's metadata.yaml, broken or with bad skysense values, is one
line naming the file (and the key), exit 1, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from skysense.cli import main
from skysense.testing import edited_bag

ROWS = [
    {"frame": i, "t": 0.1 * i, "lat": 47.95 + 1e-5 * i, "lon": 11.6, "alt": 1500.0,
     "roll": 0.0, "pitch": 0.0, "yaw": 0.0, "pan": 0.0, "tilt": 0.0, "gimbal_roll": 0.0}
    for i in range(4)
]


@pytest.fixture
def exported(tmp_path: Path, make_clip) -> Path:
    """A four-frame clip written as a bag by ``skysense data export-bag``."""
    clip = make_clip(tmp_path / "src" / "clip", ROWS, lever=(0.5, 0.0, -0.2))
    assert main(["data", "export-bag", str(clip), "--out", str(tmp_path / "src" / "bag")]) == 0
    return tmp_path / "src" / "bag"


def _import(bag: Path, out: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(["data", "import-bag", str(bag), "--out", str(out)])
    return rc, capsys.readouterr().err.strip()


def test_the_exported_bag_imports(exported: Path, tmp_path: Path, capsys) -> None:
    rc, err = _import(exported, tmp_path / "back", capsys)
    assert rc == 0, err


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda b: b["clip"].__setitem__("lever_arm_body", ["a", "b", "c"]),
         "custom_data skysense.clip.lever_arm_body must be three numbers, got ['a', 'b', 'c']"),
        (lambda b: b.__setitem__("time_origin_ns", "abc"),
         "custom_data skysense.time_origin_ns must be a whole number of ns in [0, 2^63), "
         "got 'abc'"),
        (lambda b: b["clip"].__setitem__("fps", float("nan")),
         "custom_data skysense.clip.fps must be a positive number, got nan"),
    ],
    ids=["lever_arm_body", "time_origin_ns", "fps"],
)
def test_a_bad_metadata_value_is_one_line_naming_the_key(
    exported: Path, tmp_path: Path, capsys, change, expected
) -> None:
    bag = edited_bag(exported, tmp_path / "bag", change)
    rc, err = _import(bag, tmp_path / "clip", capsys)
    assert rc == 1 and err == f"error: {bag / 'metadata.yaml'}: {expected}"
    assert not (tmp_path / "clip").exists()


def test_a_broken_metadata_yaml_is_one_line_with_line_and_column(
    exported: Path, tmp_path: Path, capsys
) -> None:
    import shutil

    bag = tmp_path / "bag"
    shutil.copytree(exported, bag)
    lines = (bag / "metadata.yaml").read_text().splitlines()
    # an unclosed flow sequence: PyYAML reports it where the next mapping key begins
    at = next(i for i, ln in enumerate(lines) if ln.strip().startswith("message_count:"))
    lines[at] = lines[at].replace(": ", ": [", 1)  # "message_count: [20"
    (bag / "metadata.yaml").write_text("\n".join(lines) + "\n")
    rc, err = _import(bag, tmp_path / "clip", capsys)
    assert rc == 1 and len(err.splitlines()) == 1, err
    column = lines[at + 1].index(":") + 1  # 1-based, at the next key's colon
    assert err == (f"error: {bag / 'metadata.yaml'}: not valid YAML: expected ',' or ']', "
                   f"but got ':' at line {at + 2} column {column}"), err
    assert not (tmp_path / "clip").exists()
