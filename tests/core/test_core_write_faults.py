"""core.files' refused writes: the words, the path shown, and the CLI's one line.

Hand-made OSErrors check the errno table and the names shown (never a hidden staging or temp
name); real ones check a file where a folder should be and a folder without write permission
(the second needs a user without CAP_DAC_OVERRIDE: root is let through, so it is skipped for
root). tests/test_fault_injection.py injects the same errors into every command.
"""

from __future__ import annotations

import errno
import os
import shutil
import sqlite3
from pathlib import Path

import pytest

from skysense import cli
from skysense.cli import main
from skysense.core import files
from skysense.core.errors import WriteError
from skysense.core.files import fault_words, shown_path, staged_folder, swap_in, writing


def _oserror(err: int, path: str | None = "x") -> OSError:
    return OSError(err, os.strerror(err), path)


@pytest.mark.parametrize(("err", "words"), [
    (errno.EACCES, "permission denied"),
    (errno.EPERM, "permission denied"),
    (errno.EROFS, "read-only filesystem"),
    (errno.ENOSPC, "no space left on the device"),
    (errno.EDQUOT, "no space left on the device (disk quota exceeded)"),
    (errno.EBUSY, "busy (a mount point?)"),
    (errno.ENOTDIR, "not a folder"),
    (errno.EEXIST, "exists already"),
    (errno.ESTALE, "stale file handle"),  # not in the table: the system's words, lower case
])
def test_the_errno_table(err, words, tmp_path) -> None:
    assert fault_words(_oserror(err, str(tmp_path / "missing"))) == words


def test_sqlite_and_errors_that_are_no_refused_write() -> None:
    assert fault_words(sqlite3.OperationalError("database or disk is full")) == (
        "no space left on the device")
    assert fault_words(sqlite3.OperationalError("attempt to write a readonly database")) == (
        "read-only (filesystem or permissions)")
    assert fault_words(sqlite3.OperationalError("no such table: messages")) is None
    assert fault_words(OSError("cannot encode x.png")) is None  # no errno: a bug, not the disk
    assert fault_words(ValueError("x")) is None


def test_a_file_in_the_way_is_named(tmp_path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    assert fault_words(_oserror(errno.EEXIST, str(notes))) == f"not a folder ({notes} is a file)"
    deep = notes / "a" / "run"
    assert fault_words(_oserror(errno.ENOTDIR, str(deep))) == f"not a folder ({notes} is a file)"


def test_shown_paths_hide_staging_and_temp_names() -> None:
    assert shown_path("runs/.c250.staging-41-ab12cd34/c250/.metrics.json.0a1b2c3d4e5f.json") == (
        Path("runs/c250/metrics.json"))
    assert shown_path("runs/.c250.staging-41-ab12cd34") == Path("runs/c250")
    assert shown_path("out/.bag.0a1b2c3d4e5f.partial/bag/bag.db3") == Path("out/bag/bag.db3")
    assert shown_path("/m/.model.onnx.0a1b2c3d4e5f.onnx") == Path("/m/model.onnx")
    kept = "/home/me/.config/skysense/x.yaml"  # a hidden folder that is no temp name
    assert shown_path(kept) == Path(kept)


def test_writing_names_the_target_and_passes_reads_on(tmp_path) -> None:
    out = tmp_path / "run"
    staging = tmp_path / ".run.staging-1-ab"
    with pytest.raises(WriteError) as info, writing(out, staging, kept=out, what="run"):
        raise _oserror(errno.ENOSPC, str(staging / "run" / "grid.npz"))
    assert str(info.value) == (f"cannot write {out}/grid.npz: no space left on the device; "
                               f"the earlier run at {out} was kept")
    assert isinstance(info.value.__cause__, OSError)  # --debug shows where it came from
    with pytest.raises(WriteError, match=rf"^cannot write {out}: read-only filesystem$"), \
            writing(out, staging):
        raise _oserror(errno.EROFS, str(tmp_path))  # a parent of the target: its mkdir
    clip_frame = tmp_path / "clip" / "frames" / "000001.png"
    with pytest.raises(PermissionError), writing(out, staging):  # a read: not ours to word
        raise PermissionError(errno.EACCES, "Permission denied", str(clip_frame))


def test_a_failed_second_rename_puts_the_old_folder_back(tmp_path, monkeypatch) -> None:
    """The two-rename swap (no renameat2): the old folder is parked in the staging folder,
    then the new one moved in; when that fails, the old one must go back."""
    out, wrapper = tmp_path / "run", tmp_path / ".run.staging-1-ab"
    (out).mkdir()
    (out / "metrics.json").write_text("old")
    (wrapper / "run").mkdir(parents=True)
    (wrapper / "run" / "metrics.json").write_text("new")
    monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    real = os.replace

    def second_fails(src, dst):
        if Path(src) == wrapper / "run":
            raise _oserror(errno.ENOSPC, str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    with pytest.raises(OSError):
        swap_in(wrapper / "run", out)
    assert (out / "metrics.json").read_text() == "old" and not (wrapper / "old").exists()


def test_a_failed_copy_keeps_its_errno(tmp_path, monkeypatch) -> None:
    """``copytree`` gathers failures into an errno-less shutil.Error; the report's copy of a
    run must say "no space left", not list tuples."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "m.json").write_text("{}")
    with staged_folder(out, "m.json") as d:
        (d / "m.json").write_text("{}")

    def full(src, dst, *a, **k):
        raise _oserror(errno.ENOSPC, str(dst))

    monkeypatch.setattr(os, "link", full)
    monkeypatch.setattr(shutil, "copy2", full)
    with pytest.raises(WriteError, match=r"run/m\.json: no space left on the device; the "
                                         r"earlier output at .* was kept$"), \
            staged_folder(out, "m.json", keep=True):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_the_cli_words_a_stray_oserror_and_keeps_bugs_loud(tmp_path, monkeypatch,
                                                           capsys) -> None:
    """An OSError no core.files writer wrapped (a command's own mkdir) is still one line,
    "cannot write" where the path was being made (it is not there); one without an errno is
    a bug and keeps its traceback, as does --debug."""
    there = tmp_path / "there.png"
    there.write_bytes(b"")
    def raising(exc):
        def get_command(self, ctx, name):
            import click

            @click.command(name)
            def cmd() -> None:
                raise exc
            return cmd
        return get_command

    cases = [(_oserror(errno.ENOSPC, "out/.a.0a1b2c3d4e5f.tmp"),
              "error: cannot write out/a: no space left on the device"),
             (_oserror(errno.EACCES, "out/a"), "error: cannot write out/a: permission denied"),
             (_oserror(errno.EACCES, str(there)), f"error: {there}: permission denied"),
             (sqlite3.OperationalError("database or disk is full"),
              "error: cannot write a database: no space left on the device")]
    for exc, line in cases:
        monkeypatch.setattr(cli.LazyGroup, "get_command", raising(exc))
        assert main(["demo"]) == 1
        assert capsys.readouterr().err.splitlines() == [line]
    monkeypatch.setattr(cli.LazyGroup, "get_command", raising(OSError("no errno")))
    with pytest.raises(OSError, match="no errno"):
        main(["demo"])
    monkeypatch.setattr(cli.LazyGroup, "get_command", raising(_oserror(errno.ENOSPC)))
    with pytest.raises(OSError):
        main(["--debug", "demo"])


def test_a_file_where_the_folder_should_be(tmp_path, monkeypatch, capsys) -> None:
    """Real (no injection): ``--out notes.txt/run`` and ``--out notes.txt/a/run``."""
    monkeypatch.chdir(tmp_path)
    Path("notes.txt").write_text("mine")
    for out in ("notes.txt/run", "notes.txt/a/run"):
        assert main(["sim", "dataset", "--n", "1", "--size", "32x32", "--workers", "1",
                     "--out", out]) == 1
        assert capsys.readouterr().err.splitlines() == [
            f"error: cannot write {out}: not a folder (notes.txt is a file)"]
    assert Path("notes.txt").read_text() == "mine"
    assert sorted(os.listdir()) == ["notes.txt"]


def test_a_folder_without_write_permission(tmp_path, capsys) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        try:
            (locked / "probe").mkdir()
        except PermissionError:
            pass
        else:  # root (CAP_DAC_OVERRIDE) is let through; the injected EACCES cases still run
            pytest.skip(f"euid {os.geteuid()} writes into a 0o500 folder anyway")
        assert main(["sim", "dataset", "--n", "1", "--size", "32x32", "--workers", "1",
                     "--out", str(locked / "ds")]) == 1
        assert capsys.readouterr().err.splitlines() == [
            f"error: cannot write {locked / 'ds'}: permission denied"]
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


def test_an_old_folder_that_cannot_go_back_is_left_for_recovery(tmp_path, monkeypatch) -> None:
    """Both the move-in and the move-back refused: the old run stays parked in the staging
    folder (which recover_folder puts back on the next use), never removed with it."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("old")
    monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    real = os.replace

    def only_parking(src, dst):
        if Path(dst).name != "old":
            raise _oserror(errno.EIO, str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", only_parking)
    with pytest.raises(WriteError) as info, staged_folder(out, "metrics.json", "run") as d:
        (d / "metrics.json").write_text("new")
    parked = [p / "old" for p in tmp_path.iterdir() if ".staging-" in p.name]
    assert [(p / "metrics.json").read_text() for p in parked] == ["old"] and not out.exists()
    assert str(info.value) == (f"cannot write {out}: input/output error (a failing disk?); "
                               f"the earlier run at {parked[0]} was kept")
