"""core.files: the one way skysense writes files and folders, and a check that it is the one.

Atomic writes keep the old file on failure and are as readable as plain ones; a staged folder
is swapped in whole, refuses another kind of folder, leaves nothing behind on failure, and a
swap interrupted between its two renames (systems without renameat2) is undone on the next
use. The last test keeps hand-written temp-and-rename code, JSON sanitisers and tqdm set-ups
from coming back outside core (files owned by work in progress elsewhere are listed).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from skysense.core import files
from skysense.core.errors import DataError
from skysense.core.files import (
    jsonable,
    open_atomic,
    recover_folder,
    staged_folder,
    write_json_atomic,
    write_text_atomic,
)

SRC = Path(files.__file__).resolve().parents[1]


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "a.txt"
    write_text_atomic(target, "old\n")
    with pytest.raises(RuntimeError), open_atomic(target, "w") as fh:
        fh.write("half")
        raise RuntimeError("killed")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_files_are_as_readable_as_plain_ones(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "r.html", "x")
        with staged_folder(tmp_path / "run", "m.json") as d:
            (d / "m.json").write_text("{}")
    finally:
        os.umask(old)
    assert (tmp_path / "r.html").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o755


def test_json_has_no_nan_and_no_numpy(tmp_path: Path) -> None:
    data = {"a": math.nan, "b": np.float32(1.5), "c": [np.int64(2), math.inf], "d": np.bool_(1),
            "e": np.arange(2)}
    assert jsonable(data) == {"a": None, "b": 1.5, "c": [2, None], "d": True, "e": [0, 1]}
    write_json_atomic(tmp_path / "m.json", data)
    assert json.loads((tmp_path / "m.json").read_text())["a"] is None


def test_staged_folder_swaps_in_whole_and_refuses_other_folders(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with staged_folder(out, "metrics.json", "run") as d:
        assert d.name == "run" and d != out
        (d / "metrics.json").write_text("1")
        (d / "old_only.txt").write_text("x")
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "old_only.txt"]
    with staged_folder(out, "metrics.json", "run") as d:
        (d / "metrics.json").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]  # replaced whole
    with pytest.raises(ValueError), staged_folder(out, "metrics.json", "run") as d:
        (d / "metrics.json").write_text("3")
        raise ValueError
    assert (out / "metrics.json").read_text() == "2"
    other = tmp_path / "photos"
    other.mkdir()
    (other / "a.jpg").write_text("mine")
    with pytest.raises(DataError, match="not a skysense run"), staged_folder(other, "metrics.json",
                                                                             "run"):
        pass
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_an_interrupted_fallback_swap_is_undone(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("old")
    dead = 2**22 + 12345  # a pid that is not running
    parked = tmp_path / f".run.staging-{dead}-abcd"
    parked.mkdir()
    os.replace(out, parked / "old")  # killed between the two renames of the fallback
    (parked / "run").mkdir()
    recover_folder(out)
    assert (out / "metrics.json").read_text() == "old"
    assert not parked.exists()


#: files allowed a pattern for another reason: quantize's tempfile is a scratch folder for
#: onnxruntime's intermediate models (its output is written through core.files)
ELSEWHERE = {"export/quantize.py"}
PATTERNS = {
    "temp-and-rename": re.compile(r"os\.replace\(|\.replace\(\w+\)$|tempfile\.|mkstemp"),
    "JSON sanitiser": re.compile(r"def _(plain|jsonable)\("),
    "tqdm set-up": re.compile(r"\btqdm\("),
}


@pytest.mark.parametrize("kind", list(PATTERNS))
def test_one_way_to_write_files(kind: str) -> None:
    found = []
    for p in sorted(SRC.rglob("*.py")):
        rel = p.relative_to(SRC).as_posix()
        if rel.startswith("core/") or rel in ELSEWHERE:
            continue
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if PATTERNS[kind].search(line.split("#")[0]):
                found.append(f"{rel}:{i}: {line.strip()}")
    assert not found, f"{kind} outside skysense.core:\n" + "\n".join(found)
