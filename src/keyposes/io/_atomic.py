"""Atomic file writes that never replace a protected file (the clip's own source).

Each write goes to a temporary file beside the target, ``.NAME.PID.XXXXXXXX.tmp`` (PID:
the writing process), which is moved into place when whole. A process killed mid-write
(``SIGKILL``, a power cut) leaves its temporary behind; the next write of the same target
removes those of dead processes (and the PID-less ones of earlier versions), only regular
files of exactly that pattern, and says so with a :class:`StaleTemporaryWarning`.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
import warnings
from pathlib import Path

from keyposes.errors import OutputError

__all__ = [
    "StaleTemporaryWarning",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_writable",
    "fresh_append_file",
    "same_file",
    "stale_temporaries",
]


class StaleTemporaryWarning(UserWarning):
    """Temporary files an interrupted write of the same target left were removed."""


# Read once at import: os.umask can only be read by setting it, which would race with
# other threads if done on every write.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def same_file(a, b) -> bool:
    """Whether paths ``a`` and ``b`` name the same file (symlinks and hard links followed)."""
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


# mkstemp's random part: 8 characters of [a-z0-9_].
_RANDOM = r"[a-z0-9_]{8}"


def stale_temporaries(directory, name: str) -> list[Path]:
    """The temporaries of target ``name`` in ``directory`` that no live process is writing.

    ``.NAME.PID.XXXXXXXX.tmp`` whose PID no longer runs, and ``.NAME.XXXXXXXX.tmp`` (the
    names of versions before the PID was added); regular files only, never a link.
    """
    pattern = re.compile(rf"^\.{re.escape(name)}\.(?:(\d+)\.)?{_RANDOM}\.tmp$")
    out = []
    try:
        entries = os.listdir(directory)
    except OSError:
        return []
    for entry in entries:
        m = pattern.match(entry)
        if m is None:
            continue
        if m.group(1) is not None and _alive(int(m.group(1))):
            continue
        p = Path(directory) / entry
        try:
            if stat.S_ISREG(os.lstat(p).st_mode):
                out.append(p)
        except OSError:
            continue
    return sorted(out)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # another user's process, or not a PID this system has: leave it
    return True


def _remove_stale(directory: Path, path: Path) -> None:
    removed = []
    for p in stale_temporaries(directory, path.name):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(p)
            removed.append(p.name)
    if removed:
        warnings.warn(
            f"{path}: removed {len(removed)} temporary file{'s' if len(removed) != 1 else ''} an "
            f"interrupted write of it left: {', '.join(removed)}",
            StaleTemporaryWarning,
            stacklevel=4,
        )


def _open_temporary(path, protect) -> tuple[Path, Path, int, str]:
    """Refuse a protected or impossible target; else a temporary file beside it."""
    path = Path(os.fspath(path))
    for p in protect:
        if p is not None and same_file(path, p):
            raise OutputError(
                "refusing to overwrite the file this clip was read from; choose another output path",
                path=str(path),
            )
    if path.is_dir():
        raise OutputError("is a directory, expected a file path to write", path=str(path))
    directory = path.parent if str(path.parent) else Path(".")
    _remove_stale(directory, path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        # name the file asked for, not the temporary one
        raise OSError(exc.errno, _why_not(directory, exc), str(path)) from None
    return path, directory, fd, tmp


def check_writable(path, *, protect=()) -> Path:
    """Refuse, before any work, a target that :func:`atomic_write_bytes` would refuse.

    Creates and removes one empty temporary file beside ``path``; ``path`` itself is not
    touched. Raises what :func:`atomic_write_bytes` raises (``OutputError``, ``OSError``).
    """
    path, _, fd, tmp = _open_temporary(path, protect)
    os.close(fd)
    os.unlink(tmp)
    return path


def atomic_write_bytes(path, data: bytes, *, protect=()) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one.

    The data go to a temporary file in the target's directory (so the final
    ``os.replace`` is a rename within one file system), which is flushed and fsynced
    before it is moved into place; on any error the temporary file is removed and the
    target is left as it was.

    Parameters
    ----------
    path : str or path-like
        Target file.
    data : bytes
    protect : iterable of str or path-like
        Files that must never be replaced (e.g. the file a clip was read from).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        If ``path`` is one of ``protect`` or a folder.
    """
    path, directory, fd, tmp = _open_temporary(path, protect)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates the file 0600; give it the mode a plain open() would have
        # (or keep the mode of the file being replaced).
        try:
            mode = path.stat().st_mode & 0o7777
        except FileNotFoundError:
            mode = 0o666 & ~_UMASK
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_directory(directory)
    return path


def _why_not(directory: Path, exc: OSError) -> str:
    """Why a file cannot be created in ``directory``, in a user's words."""
    probe = directory
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        return f"cannot write here: {probe} is a file, not a folder"
    if not directory.exists():
        return f"cannot write here: the folder {directory} does not exist"
    return f"cannot write here: {exc.strerror}"


def atomic_write_text(path, text: str, *, protect=(), encoding: str = "utf-8") -> Path:
    """:func:`atomic_write_bytes` for text; newlines are written as ``\\n``.

    A file name that is not UTF-8 (legal on Linux) reaches Python as a ``str`` with
    surrogate escapes; it is written back as its own bytes (``surrogateescape``), so a CSV or
    text output holding such a path is lossless instead of failing to encode.
    """
    return atomic_write_bytes(path, text.encode(encoding, errors="surrogateescape"), protect=protect)


def fresh_append_file(path) -> int:
    """An empty file at ``path``, open for appending; never written through a link.

    The new file is made beside ``path`` (``O_EXCL | O_NOFOLLOW``) and renamed over it, so
    whatever was there is replaced, never truncated: another name of that file (a hard link)
    keeps its content. A symbolic link (or anything but a regular file) at ``path`` is refused.

    Returns
    -------
    int
        A descriptor opened ``O_WRONLY | O_APPEND | O_NOFOLLOW``; the caller closes it.

    Raises
    ------
    OutputError
        ``path`` is a symbolic link, a folder or another non-regular file.
    """
    path = Path(os.fspath(path))
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        what = "a symbolic link" if stat.S_ISLNK(st.st_mode) else "not a regular file"
        raise OutputError(
            f"is {what}: keyposes never writes through a link or into a special file; "
            "remove it, or give another output folder",
            path=str(path),
        )
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=directory)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return os.open(path, os.O_WRONLY | os.O_APPEND | getattr(os, "O_NOFOLLOW", 0))


def _fsync_directory(directory: Path) -> None:
    # Makes the rename itself durable on POSIX; Windows cannot open directories.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
