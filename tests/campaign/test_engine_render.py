"""``skysense sim --scheduler``: a render on a Dask cluster writes the files a local one does."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("distributed")

from skysense.cli import main
from skysense.engine.mapping import chunk_size


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize(
    "args",
    [
        ["sim", "dataset", "--n", "6", "--size", "64x48", "--seed", "5", "--val-frac", "0.34"],
        ["sim", "clip", "--max-frames", "5", "--size", "96x64", "--fps", "2"],
    ],
    ids=["dataset", "clip"],
)
def test_cluster_render_is_byte_identical(cluster_address: str, tmp_path: Path, args: list[str]):
    local, remote = tmp_path / "local", tmp_path / "remote"
    assert main([*args, "--workers", "1", "--out", str(local)]) == 0
    assert main([*args, "--scheduler", cluster_address, "--out", str(remote)]) == 0
    a, b = _files(local), _files(remote)
    assert len(a) > 5 and a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_chunks_balance_small_jobs_and_bound_big_ones():
    assert chunk_size(5, 2) == 1
    assert chunk_size(100_000, 16) == 64
    assert chunk_size(1000, 4) == 31
