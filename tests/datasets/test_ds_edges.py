"""Dataset edges: a misspelt split key and a dangling image symlink are named, not skipped."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from skysense.cli import main
from skysense.core.errors import DataError
from skysense.datasets import make_toy_dataset, open_dataset


def _check(path: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(["data", "check", str(path)])
    out = capsys.readouterr()
    return rc, out.out + out.err


def test_misspelt_split_key_gets_did_you_mean(tmp_path: Path, capsys) -> None:
    root = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 48))
    y = root / "dataset.yaml"
    y.write_text(y.read_text().replace("train:", "trian:"))
    rc, out = _check(root, capsys)
    assert rc == 1 and "unknown key 'trian', did you mean 'train'" in out, out
    with pytest.raises(DataError, match="did you mean 'train'"):
        open_dataset(root, "val")


def test_foreign_keys_are_still_ignored(tmp_path: Path, capsys) -> None:
    root = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 48))
    y = root / "dataset.yaml"
    y.write_text(y.read_text() + "download: https://example.org/x.zip\nroboflow: {a: 1}\n")
    assert _check(root, capsys)[0] == 0


def test_dangling_image_symlink_is_named(tmp_path: Path, capsys) -> None:
    root = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 48))
    link = root / "train" / "images" / "gone.png"
    os.symlink(tmp_path / "nowhere.png", link)
    rc, out = _check(root, capsys)
    assert rc == 1, out
    assert any("gone.png" in ln and "broken symlink" in ln for ln in out.splitlines()), out
    ds = open_dataset(root, "train")
    assert any(p.name == "gone.png" for p in ds.image_paths)  # listed, so reading names it
