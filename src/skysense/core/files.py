"""Writing files so that a reader, a crash or a SIGKILL never sees half of one.

Every writer in skysense goes through here. A file is written under a hidden name beside its
target and renamed over it (``os.replace`` is atomic on one filesystem). A folder of outputs
(a run, a segment output) is built whole in a hidden staging folder beside its target and
swapped in at the end, with Linux's ``renameat2(RENAME_EXCHANGE)`` where the system has it,
so the target path holds either the old folder or the new one at every instant.

Temporary names are ``.NAME.<random>.tmp`` (files) and ``.NAME.staging-<pid>-<random>/NAME``
(folders); they are never ``mkstemp``'s, whose files are private (0o600): a report moved into
place from one would not be readable by others.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import math
import os
import secrets
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from skysense.core.errors import DataError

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
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = aside_path(path, path.suffix or ".tmp")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
        kwargs.setdefault("newline", "")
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
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = aside_path(path, path.suffix if suffix is None else suffix)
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
    """
    out = Path(out)
    recover_folder(out)
    check_replaceable(out, marker, what)
    out.parent.mkdir(parents=True, exist_ok=True)
    wrapper = out.parent / f".{out.name}{_STAGING}{os.getpid()}-{secrets.token_hex(4)}"
    wrapper.mkdir()
    staged = wrapper / out.name
    try:
        if keep and out.is_dir():
            shutil.copytree(out, staged, copy_function=_link_or_copy, symlinks=True)
        else:
            staged.mkdir()
        yield staged
        swap_in(staged, out)
    except BaseException:
        shutil.rmtree(wrapper, ignore_errors=True)
        raise


def _link_or_copy(src: str, dst: str) -> None:
    """Hard-link a file (every writer here replaces files by rename, never in place)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)
