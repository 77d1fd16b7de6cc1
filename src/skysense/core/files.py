"""Writing files so that a reader, a crash or a SIGKILL never sees half of one.

Every writer in skysense goes through here. A file is written under a hidden name beside its
target and renamed over it (``os.replace`` is atomic on one filesystem). A folder of outputs
(a run, a segment output) is built whole in a hidden staging folder beside its target and
swapped in at the end, with Linux's ``renameat2(RENAME_EXCHANGE)`` where the system has it,
so the target path holds either the old folder or the new one at every instant.

Temporary names are ``.NAME.<random>.tmp`` (files) and ``.NAME.staging-<pid>-<random>/NAME``
(folders); they are never ``mkstemp``'s, whose files are private (0o600): a report moved into
place from one would not be readable by others.

A write the system refuses (permission, a read-only or full filesystem, a file where a folder
should be, a busy mount point) leaves as one :class:`~skysense.core.errors.WriteError` that
names the user's path, not a hidden one, and says whether the earlier output was kept.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import math
import os
import re
import secrets
import shutil
import sqlite3
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from skysense.core.errors import DataError, WriteError

_STAGING = ".staging-"


def aside_path(path: str | Path, suffix: str = ".tmp") -> Path:
    """A fresh hidden name next to ``path`` to write to before moving it into place."""
    path = Path(path)
    return path.parent / f".{path.name}.{secrets.token_hex(6)}{suffix}"


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "wb", **kwargs: Any) -> Iterator[IO]:
    """Open a hidden sibling of ``path`` for writing; on success it replaces ``path``.

    On an exception the sibling is removed and ``path`` is untouched. ``mode`` is ``"wb"``
    or ``"w"`` (text, UTF-8 unless ``encoding`` is given).

    Raises:
        WriteError: the system refused the write (naming ``path``; see :func:`writing`).
    """
    path = Path(path)
    tmp = aside_path(path, path.suffix or ".tmp")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
        kwargs.setdefault("newline", "")
    with writing(path, tmp):
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            with open(tmp, mode.replace("w", "x"), **kwargs) as fh:
                yield fh
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def write_via(path: str | Path, write: Callable[[Path], object], suffix: str | None = None) -> None:
    """Let ``write(tmp)`` write a hidden sibling of ``path`` (for writers that want a file
    name: ``np.savez``, OctoMap, ONNX), then move it into place; on an exception the sibling
    is removed and ``path`` is untouched."""
    path = Path(path)
    tmp = aside_path(path, path.suffix if suffix is None else suffix)
    with writing(path, tmp):
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            write(tmp)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with open_atomic(path, "wb") as fh:
        fh.write(data)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (newlines written as given)."""
    with open_atomic(path, "w") as fh:
        fh.write(text)


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types: numpy scalars and arrays unwrapped, NaN and inf as null.

    JSON has no NaN; Python's ``json`` would write the invalid token ``NaN``.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return jsonable(value.tolist())  # numpy scalars and arrays
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write ``data`` (through :func:`jsonable`) as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(jsonable(data), indent=2) + "\n")


# ----------------------------------------------------------------------------------------------
# folders


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stale_stagings(out: Path) -> Iterator[Path]:
    """Staging folders of ``out`` left by processes that no longer run (killed mid-way)."""
    for p in out.parent.glob(f".{out.name}{_STAGING}*"):
        pid = p.name[len(out.name) + 1 + len(_STAGING):].split("-")[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            yield p


def recover_folder(out: str | Path) -> None:
    """Finish or undo a swap that a kill interrupted, then remove dead stagings.

    Only the two-rename fallback (no ``renameat2``) can leave ``out`` missing, its old
    contents parked as ``STAGING/old``; that folder is moved back.
    """
    out = Path(out)
    for stale in list(_stale_stagings(out)):
        if not out.exists() and (stale / "old").is_dir():
            os.replace(stale / "old", out)
        shutil.rmtree(stale, ignore_errors=True)


def check_replaceable(out: Path, marker: str, what: str) -> None:
    """Refuse an ``out`` that is a file, or a non-empty folder that is not an earlier output.

    Raises:
        DataError: naming ``out`` and the marker file it lacks.
    """
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise DataError("exists and is not a folder; choose another --out", out)
    if out.is_dir() and any(out.iterdir()) and not (out / marker).is_file():
        raise DataError(
            f"exists and is not a skysense {what} (no {marker}); choose another --out or "
            "remove it first", out)


def swap_in(staged: Path, out: Path) -> None:
    """Put the finished folder ``staged`` at ``out``, replacing an old ``out`` whole."""
    wrapper = staged.parent
    if out.exists() and _exchange(staged, out):
        shutil.rmtree(wrapper, ignore_errors=True)  # the old folder now sits at ``staged``
        return
    if out.exists():
        os.replace(out, wrapper / "old")  # fallback: a kill here is undone by recover_folder
        try:
            os.replace(staged, out)
        except BaseException:
            os.replace(wrapper / "old", out)  # the second rename failed: put the old one back
            raise
    else:
        os.replace(staged, out)
    shutil.rmtree(wrapper, ignore_errors=True)


@contextlib.contextmanager
def staged_folder(
    out: str | Path, marker: str, what: str = "output", keep: bool = False
) -> Iterator[Path]:
    """Build a folder aside and swap it in whole at ``out`` when the block succeeds.

    Args:
        out: the folder to write (missing, empty, or an earlier output holding ``marker``).
        marker: the file every complete output of this kind has (``metrics.json``).
        what: the kind of output, for the refusal message (``"run"``).
        keep: start from a copy (hard links where possible) of the existing ``out``, for
            commands that rebuild part of a folder (``skysense report``).

    Yields:
        The staging folder, named like ``out`` so titles derived from the name are right.
        On an exception it is removed and ``out`` is untouched; nothing empty is left.

    Raises:
        DataError: ``out`` is a file or another kind of folder.
        WriteError: the system refused a write, in the block too (naming ``out`` or the file
            of it that failed, and saying that an earlier output at ``out`` was kept).
    """
    out = Path(out)
    with writing(out, out.parent):  # a stale staging beside ``out`` is removed first
        recover_folder(out)
    check_replaceable(out, marker, what)
    earlier = out if (out / marker).is_file() else None
    wrapper = out.parent / f".{out.name}{_STAGING}{os.getpid()}-{secrets.token_hex(4)}"
    staged = wrapper / out.name
    with writing(out, wrapper, kept=earlier, what=what):
        out.parent.mkdir(parents=True, exist_ok=True)
        wrapper.mkdir()
        try:
            if keep and out.is_dir():
                _copy_tree(out, staged)
            else:
                staged.mkdir()
            yield staged
            swap_in(staged, out)
        except BaseException as exc:
            parked = wrapper / "old"
            if not (parked.is_dir() and not out.exists()):
                shutil.rmtree(wrapper, ignore_errors=True)
                raise
            # the old folder could not go back: say where it is (recover_folder moves it back)
            raise WriteError(out, fault_words(exc) or str(exc), parked, what) from exc


def _copy_tree(src: Path, dst: Path) -> None:
    """Copy a folder, hard-linking its files (every writer here replaces files by rename,
    never in place); the first failure is raised as itself, with its errno, not as the
    errno-less ``shutil.Error`` that ``copytree`` collects."""
    failed: list[OSError] = []

    def link_or_copy(s: str, d: str) -> None:
        try:
            os.link(s, d)
        except OSError:
            try:
                shutil.copy2(s, d)
            except OSError as exc:
                failed.append(exc)
                raise

    try:
        shutil.copytree(src, dst, copy_function=link_or_copy, symlinks=True)
    except shutil.Error:
        if failed:
            raise failed[0] from None
        raise


# ----------------------------------------------------------------------------------------------
# refused writes

#: errno -> what happened, in words: the one table behind every command's write errors
WRITE_FAULTS: dict[int, str] = {
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "read-only filesystem",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "no space left on the device (disk quota exceeded)",
    errno.EFBIG: "file too large for the filesystem",
    errno.ENOTDIR: "not a folder",
    errno.EEXIST: "exists already",
    errno.EISDIR: "is a folder, not a file",
    errno.EBUSY: "busy (a mount point?)",
    errno.ENAMETOOLONG: "name too long for the filesystem",
    errno.EIO: "input/output error (a failing disk?)",
    errno.ENOENT: "no such file or folder",
}
#: the errnos that only a write meets (the CLI says "cannot write" for these without knowing)
WRITE_ONLY = frozenset({errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EBUSY,
                        errno.EEXIST})
#: sqlite3's messages for a refused write (it raises OperationalError, no errno) -> words
_SQLITE_FAULTS = (
    ("disk is full", WRITE_FAULTS[errno.ENOSPC]),
    ("readonly database", "read-only (filesystem or permissions)"),
    ("unable to open database", "cannot create the database file"),
    ("disk i/o error", WRITE_FAULTS[errno.EIO]),
)
_HIDDEN_FOLDER = re.compile(r"\.(?P<name>.+)(?:\.staging-\d+-[0-9a-f]+|\.[0-9a-f]{12}\.partial)")
_HIDDEN_FILE = re.compile(r"\.(?P<name>.+)\.[0-9a-f]{12}(?:\.[^./]+)?")


def fault_words(exc: BaseException) -> str | None:
    """What a refused write was, in words (:data:`WRITE_FAULTS`); None for another error."""
    if isinstance(exc, sqlite3.OperationalError):
        text = str(exc).lower()
        return next((words for key, words in _SQLITE_FAULTS if key in text), None)
    if not isinstance(exc, OSError) or exc.errno is None:
        return None
    if exc.errno in (errno.ENOTDIR, errno.EEXIST):
        blocker = _file_in_the_way(exc.filename)
        if blocker is not None:
            return f"not a folder ({shown_path(blocker)} is a file)"
    return WRITE_FAULTS.get(exc.errno) or os.strerror(exc.errno).lower()


def _file_in_the_way(name: str | bytes | None) -> Path | None:
    """The nearest of ``name`` and its parents that exists and is not a folder."""
    if not isinstance(name, str):
        return None
    for p in (Path(name), *Path(name).parents):
        if p.exists() or p.is_symlink():
            return None if p.is_dir() else p
    return None


def shown_path(path: str | Path) -> Path:
    """``path`` as the user knows it: staging folders and hidden temp names taken out.

    ``runs/.c250.staging-41-ab12cd34/c250/.metrics.json.0a1b2c3d4e5f.json`` becomes
    ``runs/c250/metrics.json``.
    """
    parts = Path(path).parts
    shown: list[str] = []
    for i, part in enumerate(parts):
        folder, file = _HIDDEN_FOLDER.fullmatch(part), _HIDDEN_FILE.fullmatch(part)
        last = i + 1 == len(parts)
        if folder and not last and parts[i + 1] == folder["name"]:
            continue
        hidden = folder or file
        shown.append(hidden["name"] if hidden and last else part)
    return Path(*shown) if shown else Path(path)


@contextlib.contextmanager
def writing(
    target: str | Path, *inside: str | Path, kept: str | Path | None = None,
    what: str = "output",
) -> Iterator[None]:
    """Turn a write the system refuses inside the block into a :class:`WriteError`.

    Args:
        target: the path the user asked for; named unless the failure is below ``inside``.
        inside: the hidden files or folders being written for ``target``; a failure below
            one is named by its place in ``target`` (:func:`shown_path`).
        kept: the earlier output still in place, said in the message.
        what: the kind of output (``"run"``).

    An OSError on another path (not ``target``, its parents or below ``inside``) is a read
    and passes unchanged, as does any error that is not a refused write.
    """
    target = Path(target)
    try:
        yield
    except WriteError as exc:
        if kept is None or exc.kept is not None:
            raise
        raise WriteError(exc.path, exc.reason, kept, what) from exc
    except (OSError, sqlite3.OperationalError) as exc:
        reason = fault_words(exc)
        names = [Path(n) for n in (getattr(exc, "filename", None), getattr(exc, "filename2", None))
                 if isinstance(n, str)]
        below = [n for n in names if any(n == Path(d) or Path(d) in n.parents for d in inside)]
        if reason is None or (names and not below and not any(
                n == target or n in target.parents for n in names)):
            raise
        raise WriteError(shown_path(below[0] if below else target), reason, kept, what) from exc
