"""Refused writes in every command family: one line naming the path, exit 1, nothing lost.

The faults are injected at the OS boundary (``os.mkdir``, ``open``/``io.open`` in write
modes, ``os.replace``/``os.rename``, ``os.link``/``shutil.copy2``, the ``renameat2`` swap,
sqlite3's statements) and stay from the n-th write on, as a full or read-only disk does. Each
command then runs in-process with an earlier output in place (where the command replaces one)
and must end with exit code 1, exactly one ``error: cannot write <path>: <words>`` line on
stderr, the earlier output byte for byte as it was, and no staging folder or temp file left.

The cases of issue 25 as regression tests: a folder without write permission (injected EACCES
here; the real one in tests/core/test_core_write_faults.py), a read-only filesystem and a full
disk (every errno at ``run``; ``test_run``: a full disk keeps the earlier run and says so), a
file where a folder should be (real, in the core tests), ``report`` on a read-only bind mount
(EBUSY from the swap, ``test_report``), ``import-bag`` on a read-only filesystem,
``export-bag`` onto a full disk (sqlite's "database or disk is full") and ``campaign`` on a
read-only filesystem.
"""

from __future__ import annotations

import builtins
import errno
import hashlib
import io
import os
import shutil
import sqlite3
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.core import files

WORDS = {
    errno.EACCES: "permission denied",
    errno.EROFS: "read-only filesystem",
    errno.ENOSPC: "no space left on the device",
    errno.EEXIST: "exists already",
    errno.ENOTDIR: "not a folder",
    errno.EBUSY: "busy (a mount point?)",
}
SQLITE_MESSAGES = {errno.ENOSPC: "database or disk is full",
                   errno.EROFS: "attempt to write a readonly database"}
RUN = ["--mask-source", "truth", "--no-report"]


class Faults:
    """From the ``at``-th write on (counting from 1), every write raises ``OSError(err)``;
    with ``only``, only writes to paths containing it count and fail."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, err: int, at: int,
                 only: str | None = None) -> None:
        self.err, self.at, self.count, self.only = err, at, 0, only
        self.first: str | None = None
        real_open, real_mkdir = builtins.open, os.mkdir
        real_replace, real_rename, real_link = os.replace, os.rename, os.link
        real_copy2, real_exchange, real_connect = shutil.copy2, files._exchange, sqlite3.connect

        def fault_open(file, mode="r", *args, **kwargs):
            if isinstance(file, (str, os.PathLike)) and set(str(mode)) & set("wxa+"):
                self.hit(file)
            return real_open(file, mode, *args, **kwargs)

        def fault_mkdir(path, *args, **kwargs):
            if not os.path.lexists(path):  # an existing folder is no write (exist_ok)
                self.hit(path)
            return real_mkdir(path, *args, **kwargs)

        def two(real: Callable) -> Callable:
            def fault(src, dst, *args, **kwargs):
                self.hit(dst)
                return real(src, dst, *args, **kwargs)
            return fault

        def fault_connect(*args, **kwargs):
            return _Connection(real_connect(*args, **kwargs), self)

        monkeypatch.setattr(builtins, "open", fault_open)
        monkeypatch.setattr(io, "open", fault_open)
        monkeypatch.setattr(os, "mkdir", fault_mkdir)
        monkeypatch.setattr(os, "replace", two(real_replace))
        monkeypatch.setattr(os, "rename", two(real_rename))
        monkeypatch.setattr(os, "link", two(real_link))
        monkeypatch.setattr(shutil, "copy2", two(real_copy2))
        monkeypatch.setattr(files, "_exchange", two(real_exchange))
        monkeypatch.setattr(sqlite3, "connect", fault_connect)

    def hit(self, path: object) -> None:
        if self.only is not None and self.only not in str(path):
            return
        self.count += 1
        if self.count >= self.at:
            self.first = self.first or str(path)
            raise OSError(self.err, os.strerror(self.err), str(path))

    def hit_sql(self) -> None:
        try:
            self.hit("database")
        except OSError as exc:
            raise sqlite3.OperationalError(SQLITE_MESSAGES.get(self.err, "disk I/O error")) from exc


class _Connection:
    """A sqlite3 connection whose statements are writes for :class:`Faults`."""

    def __init__(self, conn: sqlite3.Connection, faults: Faults) -> None:
        self._conn, self._faults = conn, faults

    def __getattr__(self, name: str) -> object:
        return getattr(self._conn, name)

    def execute(self, *args):
        self._faults.hit_sql()
        return self._conn.execute(*args)

    def executescript(self, *args):
        self._faults.hit_sql()
        return self._conn.executescript(*args)

    def cursor(self) -> _Connection:
        return _Connection(self._conn.cursor(), self._faults)


def _snapshot(root: Path) -> dict[str, str]:
    if root.is_file():
        return {".": hashlib.sha256(root.read_bytes()).hexdigest()}
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*")
                  if ".staging-" in p.name or p.name.endswith((".tmp", ".partial"))
                  or files._HIDDEN_FILE.fullmatch(p.name))


def expect_one_line(capsys: pytest.CaptureFixture, rc: int, named: Path, words: str) -> str:
    """Exit 1 and exactly one stderr line: ``error: cannot write <named...>: <words>``."""
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert rc == 1, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: cannot write {named}"), err
    assert words in lines[0] and ".staging-" not in lines[0] and ".tmp" not in lines[0], err
    return lines[0]


def check_fault(monkeypatch, capsys, argv: list[str], out: Path, err: int, at: int,
                kept: str | None = None, earlier: Path | None = None,
                words: str | None = None) -> tuple[str, str]:
    """Run ``argv`` failing from the ``at``-th write; the earlier output must stay as it was.

    Returns:
        The error line and the path the first refused write was for.
    """
    earlier = out if earlier is None else earlier
    before = _snapshot(earlier) if earlier.exists() else None
    capsys.readouterr()
    with monkeypatch.context() as m:
        faults = Faults(m, err, at)
        rc = main(argv)
    assert faults.first is not None, f"no write reached #{at} ({faults.count} writes)"
    line = expect_one_line(capsys, rc, out, WORDS[err] if words is None else words)
    if before is None:
        assert not earlier.exists(), line
    else:
        assert _snapshot(earlier) == before, line
        if kept:
            assert line.endswith(f"; the earlier {kept} at {earlier} was kept"), line
    assert _leftovers(out.parent) == [], line
    return line, faults.first


def sweep(monkeypatch, capsys, argv: list[str], out: Path, err: int = errno.ENOSPC,
          kept: str | None = None, earlier: Path | None = None,
          words: str | None = None) -> list[str]:
    """Count the writes of a clean ``argv``, then fail it at the first, the middle and the
    last one. Without ``kept`` (a command that refuses an existing ``out``) the clean
    output is removed first.

    Returns:
        The paths the three first refused writes were for.
    """
    with monkeypatch.context() as m:
        counter = Faults(m, err, at=10**9)
        assert main(argv) == 0, capsys.readouterr().err
    n = counter.count
    assert n >= 3, n
    if kept is None:
        shutil.rmtree(out)
    return [check_fault(monkeypatch, capsys, argv, out, err, at, kept, earlier, words)[1]
            for at in (1, (n + 1) // 2, n)]


# ----------------------------------------------------------------------------------------------
# inputs, made once


@pytest.fixture(scope="module")
def clip(tmp_path_factory, request) -> Path:
    # the root conftest's clip writer (its ``tiny_clip`` fixture is per test; this is shared)
    write_tiny_clip = next(p.write_tiny_clip for p in request.config.pluginmanager.get_plugins()
                           if hasattr(p, "write_tiny_clip"))
    return write_tiny_clip(tmp_path_factory.mktemp("clip") / "clip", n=6, size=(64, 48))


@pytest.fixture(scope="module")
def earlier_run(clip, tmp_path_factory) -> Path:
    """A finished run (no report: plots are slow) that the faulted commands must keep."""
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(["run", "--clip", str(clip), *RUN, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> Path:
    from skysense.datasets.toy import make_toy_dataset

    return make_toy_dataset(tmp_path_factory.mktemp("toy") / "toy", 3, 2, size=(48, 32), seed=7)


# ----------------------------------------------------------------------------------------------
# every errno at one cheap command (run), at the first write and at a later one


@pytest.mark.parametrize("at", [1, 6])
@pytest.mark.parametrize("err", sorted(WORDS), ids=lambda e: errno.errorcode[e])
def test_every_errno_is_one_line_and_keeps_the_earlier_run(err, at, clip, earlier_run,
                                                           monkeypatch, capsys) -> None:
    argv = ["run", "--clip", str(clip), *RUN, "--out", str(earlier_run)]
    check_fault(monkeypatch, capsys, argv, earlier_run, err, at, kept="run")


def test_the_fallback_swap_failing_halfway_puts_the_earlier_run_back(clip, earlier_run,
                                                                     monkeypatch, capsys) -> None:
    """Without renameat2 a swap is two renames (old aside, new in); when the second fails, the
    old run must go back to its place, not be removed with the staging folder."""
    argv = ["run", "--clip", str(clip), *RUN, "--out", str(earlier_run)]
    before = _snapshot(earlier_run)
    with monkeypatch.context() as m:
        m.setattr(files, "_exchange", lambda a, b: False)
        real = os.replace

        def into_place_fails(src, dst):
            if Path(dst) == earlier_run and Path(src).name == earlier_run.name:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
            return real(src, dst)

        m.setattr(os, "replace", into_place_fails)
        rc = main(argv)
    line = expect_one_line(capsys, rc, earlier_run, "no space left on the device")
    assert line.endswith(f"the earlier run at {earlier_run} was kept")
    assert _snapshot(earlier_run) == before
    assert _leftovers(earlier_run.parent) == []


# ----------------------------------------------------------------------------------------------
# every family at one errno (no space left): the first, the middle and the last write


def test_run(clip, earlier_run, monkeypatch, capsys) -> None:
    """A full disk during ``run`` keeps the earlier run, and says so; the last write is the
    swap (renameat2), which a bind-mounted run folder refuses with EBUSY."""
    argv = ["run", "--clip", str(clip), *RUN, "--out", str(earlier_run)]
    failed = sweep(monkeypatch, capsys, argv, earlier_run, kept="run")
    assert Path(failed[-1]) == earlier_run  # the swap's target
    assert ".staging-" in failed[1]  # mid-way: a file of the new run


def test_segment(tmp_path, monkeypatch, capsys) -> None:
    from skysense.export.fixed_model import write_fixed_output_model

    rows = np.zeros((4 + 1 + 32, 84), np.float32)
    rows[:5, 0] = [20, 20, 16, 16, 0.9]
    protos = np.zeros((32, 16, 16), np.float32)
    model = write_fixed_output_model(tmp_path / "m.onnx", rows, protos,
                                     metadata={"names": {0: "cloud"}, "task": "segment"})
    imgs = [tmp_path / f"{k}.png" for k in "abc"]
    for p in imgs:
        cv2.imwrite(str(p), np.full((64, 64, 3), 40, np.uint8))
    out = tmp_path / "seg"
    argv = ["segment", "--model", str(model), *map(str, imgs), "--out", str(out)]
    assert main(argv) == 0
    sweep(monkeypatch, capsys, argv, out, kept="segment output")


def _one_plot(run_dir: Path) -> list[Path]:
    """``report.page.make_plots`` with one tiny figure, written the same way (the real six
    take seconds of matplotlib, and what is under test is where they are written)."""
    from skysense.core.files import write_bytes_atomic

    p = run_dir / "plots" / "fig08_features.png"
    p.parent.mkdir(exist_ok=True)
    write_bytes_atomic(p, cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes())
    return [p]


def test_report(earlier_run, monkeypatch, capsys) -> None:
    """``skysense report`` rebuilds a run aside, from hard links of its files: refused at the
    staging folder, at the links (and the copies they fall back to), at the first file of the
    report itself, half-way and at the swap, which a read-only bind mount of the run refuses
    with EBUSY: each keeps the run as it was."""
    from skysense.report import page

    monkeypatch.setattr(page, "make_plots", _one_plot)
    argv = ["report", str(earlier_run)]
    assert main(argv) == 0  # the run with its report: what every try below starts from
    first_own = 2 + len(list(earlier_run.rglob("*"))) + 1  # staging, its copy, each entry
    failed = [check_fault(monkeypatch, capsys, argv, earlier_run, errno.ENOSPC, at, "run")[1]
              for at in (3, first_own)]
    assert ".staging-" in failed[1] and failed[1].endswith(".png"), failed  # the first plot
    failed = sweep(monkeypatch, capsys, argv, earlier_run, kept="run")
    assert Path(failed[-1]) == earlier_run  # the last write is the swap
    with monkeypatch.context() as m:
        def busy(a, b):
            raise OSError(errno.EBUSY, os.strerror(errno.EBUSY), str(b))

        m.setattr(files, "_exchange", busy)
        before = _snapshot(earlier_run)
        rc = main(argv)
    line = expect_one_line(capsys, rc, earlier_run, "busy (a mount point?)")
    assert line == (f"error: cannot write {earlier_run}: busy (a mount point?); the earlier run "
                    f"at {earlier_run} was kept")
    assert _snapshot(earlier_run) == before and _leftovers(earlier_run.parent) == []


@pytest.mark.parametrize("kind", ["clip", "dataset"])
def test_sim(kind, tmp_path, monkeypatch, capsys) -> None:
    out = tmp_path / kind
    args = (["clip", "--scenario", "paper-approach", "--max-frames", "2", "--fps", "2.5"]
            if kind == "clip" else ["dataset", "--n", "2"])
    argv = ["sim", *args, "--size", "48x32", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    sweep(monkeypatch, capsys, argv, out, kept=kind)


@pytest.mark.parametrize("cmd", [["convert", "--to", "masks"], ["split"], ["augment"]])
def test_data_writers(cmd, toy, tmp_path, monkeypatch, capsys) -> None:
    out = tmp_path / "out"
    sweep(monkeypatch, capsys, ["data", cmd[0], str(toy), *cmd[1:], "--out", str(out)], out)


@pytest.fixture(scope="module")
def bag(clip, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bag") / "bag"
    assert main(["data", "export-bag", str(clip), "--out", str(out)]) == 0
    return out


def test_import_bag(bag, tmp_path, monkeypatch, capsys) -> None:
    """On a read-only filesystem, and on one that fills up; the bag read stays as it was."""
    out = tmp_path / "back"
    argv = ["data", "import-bag", str(bag), "--out", str(out)]
    line, _ = check_fault(monkeypatch, capsys, argv, out, errno.EROFS, 1, earlier=bag)
    assert line == f"error: cannot write {out}: read-only filesystem"
    sweep(monkeypatch, capsys, argv, out, earlier=bag)


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS], ids=["ENOSPC", "EROFS"])
def test_export_bag(err, clip, tmp_path, monkeypatch, capsys) -> None:
    """sqlite3 says ``OperationalError: database or disk is full``, with no errno or path."""
    out = tmp_path / "bag"
    failed = sweep(monkeypatch, capsys, ["data", "export-bag", str(clip), "--out", str(out)],
                   out, err, words="no space left" if err == errno.ENOSPC else "read-only")
    assert "database" in failed  # sqlite's statements were among the refused writes


def test_campaign(clip, tmp_path, monkeypatch, capsys) -> None:
    """A campaign's first writes (runs/, campaign.yaml, summary.json/.csv) come before any
    worker starts; a refused one leaves no campaign folder behind."""
    out = tmp_path / "camp"
    argv = ["campaign", str(clip), "--model", "truth", "--no-report", "--workers", "1",
            "--out", str(out)]
    failed = [check_fault(monkeypatch, capsys, argv, out, errno.EROFS, at)[1]
              for at in (1, 2, 4, 7, 9)]
    assert [Path(f).name for f in failed][:2] == ["runs", "camp"]
    assert any("campaign.yaml" in f for f in failed) and any("summary" in f for f in failed)


# ----------------------------------------------------------------------------------------------
# the torch families: export and training checkpoints


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """The smallest shipped model, untrained, as a checkpoint ``skysense export`` takes."""
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)  # two test processes share two cores (as tests/training does)
    from skysense.training.checkpoint import model_config_dict, save_checkpoint
    from skysense.training.config import resolve_model_config
    from skysense.training.model import create_model

    cfg = resolve_model_config("n").for_data(nc=1, in_channels=3)
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "best.pt"
    save_checkpoint(path, {"model_config": model_config_dict(cfg),
                           "model": create_model(cfg).eval().state_dict(), "names": ["cloud"],
                           "imgsz": 64, "channels": 3, "train_config": {"imgsz": 64, "model": "n"},
                           "metrics": {}})
    return path


def test_export(checkpoint, tmp_path, monkeypatch, capsys) -> None:
    """Refused at the rename into place, after the torch export and the parity check ran (one
    export: they take seconds): the model already at --out stays, the aside file is gone."""
    out = tmp_path / "m.onnx"
    out.write_bytes(b"the earlier model")
    with monkeypatch.context() as m:
        faults = Faults(m, errno.ENOSPC, 1, only=str(out))  # not the aside .m.onnx.*.onnx
        rc = main(["export", "--weights", str(checkpoint), "--out", str(out)])
    assert faults.first == str(out)
    assert expect_one_line(capsys, rc, out, "") == (
        f"error: cannot write {out}: no space left on the device")
    assert out.read_bytes() == b"the earlier model"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.onnx"]


@pytest.mark.parametrize("at", [1, 2])
def test_training_checkpoint(at, checkpoint, tmp_path, monkeypatch) -> None:
    """``train`` writes last.pt / best.pt through ``save_checkpoint``: a full disk there is a
    WriteError naming the checkpoint (one line from the CLI), and the earlier one stays."""
    from skysense.core.errors import WriteError
    from skysense.training.checkpoint import load_checkpoint, save_checkpoint

    last = tmp_path / "run" / "last.pt"
    last.parent.mkdir()
    shutil.copyfile(checkpoint, last)
    before = _snapshot(last)
    with monkeypatch.context() as m:
        Faults(m, errno.ENOSPC, at, only="last.pt")
        with pytest.raises(WriteError) as info:
            save_checkpoint(last, {**load_checkpoint(checkpoint), "epoch": 2})
    assert str(info.value) == f"cannot write {last}: no space left on the device"
    assert _snapshot(last) == before and sorted(p.name for p in last.parent.iterdir()) == [
        "last.pt"]
