"""Helpers the text readers (BVH, ASF/AMC) share: safe file opening, strict numbers, line numbers.

Python's own ``int()`` and ``float()`` are too lenient for file formats: they accept
underscores (``9_37216`` is 937216), any Unicode decimal digit (``"٣"`` is 3, fullwidth
``"４"`` is 4), ``nan``/``inf``/``infinity``, and an integer of any length (thousands of digits
cost quadratic time, and past 4300 digits raise a bare ``ValueError``). The parsers here
accept only what the formats write: ASCII decimal numbers, finite, and integers of bounded
length. Each returns ``None`` for a token it refuses, so that the caller can name the file,
the line and what was expected in its :class:`~keyposes.errors.FormatError`.
"""

from __future__ import annotations

import math
import os
import stat

from keyposes.errors import FormatError

__all__ = [
    "MAX_DEPTH",
    "MAX_INT_DIGITS",
    "MAX_JOINTS",
    "line_of_offset",
    "parse_float",
    "parse_int",
    "quote",
    "read_regular_file",
    "require_regular_file",
]

#: Deepest joint or bone chain a reader accepts (the root is depth 0). Human skeletons are
#: 5 to 40 levels deep (MakeHuman's finger chains, 31, are the deepest seen); 256 leaves
#: room for any rig while keeping every recursive consumer (writers, viewers) far from
#: Python's recursion limit of 1000. The ASF reader uses the same limit, so every skeleton
#: it returns can be written as BVH and read back.
MAX_DEPTH = 256

#: Most joints (BVH, End Sites not counted) or bones (ASF) a reader accepts. Real skeletons
#: have 20 to about 200 (CMU 31, MakeHuman 163 with fingers and face); 10,000 leaves room
#: for any rig while keeping a hostile header to a fraction of a second: the hierarchy is
#: parsed token by token in Python, about 20 us a joint, some 20 times slower per byte than
#: the motion block (measured in ``docs/reliability.md``, "Limits").
MAX_JOINTS = 10_000

#: Longest integer a reader parses: 18 digits fit in an int64 and cost nothing to convert.
MAX_INT_DIGITS = 18

_QUOTE_LIMIT = 40


def require_regular_file(path, kind: str) -> os.stat_result:
    """Refuse anything but an existing regular file, before anything opens it.

    ``os.stat`` follows symlinks and never blocks, unlike ``open`` on a named pipe (which
    waits for a writer) or on some device files.

    Parameters
    ----------
    path : str or path-like
    kind : str
        What the file should hold, for messages (``"a BVH file"``).

    Returns
    -------
    os.stat_result
        The file's status.

    Raises
    ------
    FormatError
        For a missing path, a directory, a named pipe, a socket or a device.
    """
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise FormatError("cannot read: no such file", path=str(p)) from None
    except OSError as exc:
        raise FormatError(f"cannot read file: {exc.strerror or exc}", path=str(p)) from None
    if not stat.S_ISREG(st.st_mode):
        raise FormatError(f"is {_file_type(st.st_mode)}, expected {kind}", path=str(p))
    return st


def _file_type(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO), not a regular file"
    if stat.S_ISSOCK(mode):
        return "a socket, not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device, not a regular file"
    return "not a regular file"


def read_regular_file(path, kind: str) -> bytes:
    """The bytes of a regular file; anything else is refused without blocking.

    The path is checked with :func:`require_regular_file`, then opened with ``O_NONBLOCK``
    and checked again on the open descriptor, so a file swapped for a named pipe between the
    two steps is refused too instead of blocking the reader.

    Raises
    ------
    FormatError
        As :func:`require_regular_file`, or when the file cannot be read.
    """
    p = os.fspath(path)
    require_regular_file(p, kind)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        raise FormatError(f"cannot read file: {exc.strerror or exc}", path=str(p)) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise FormatError(f"is {_file_type(st.st_mode)}, expected {kind}", path=str(p))
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError as exc:
        raise FormatError(f"cannot read file: {exc.strerror or exc}", path=str(p)) from None
    finally:
        os.close(fd)


def line_of_offset(raw: bytes, offset: int) -> int:
    """1-based line of byte ``offset`` in ``raw``; LF, CRLF and a lone CR each end a line."""
    head = raw[:offset]
    return head.count(b"\n") + head.count(b"\r") - head.count(b"\r\n") + 1


def parse_float(token: str) -> float | None:
    """``token`` as a finite float64, or ``None``.

    Accepted: ASCII decimal literals as C's ``strtod`` reads them (``-1``, ``+.5``, ``2.``,
    ``1e-3``). Refused: underscores, non-ASCII digits, ``nan``, ``inf``, and literals that
    overflow (``1e309``). Correct rounding is Python's ``float``.
    """
    if not token.isascii() or "_" in token:
        return None
    try:
        x = float(token)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def parse_int(token: str, *, signed: bool = False, max_digits: int = MAX_INT_DIGITS) -> int | None:
    """``token`` as an int of ASCII digits (a leading ``+``, and ``-`` if ``signed``), or ``None``.

    At most ``max_digits`` digits, so a count of thousands of digits is refused in constant
    time instead of being converted.
    """
    digits = token
    if digits[:1] == "+" or (signed and digits[:1] == "-"):
        digits = digits[1:]
    if not (0 < len(digits) <= max_digits and digits.isascii() and digits.isdigit()):
        return None
    return int(token)


def quote(text, limit: int = _QUOTE_LIMIT) -> str:
    """``repr(text)``, cut to about ``limit`` characters (escapes counted), for messages."""
    text = str(text)
    r = repr(text)
    if len(r) <= limit:
        return r
    keep = text[: limit // 2]
    while len(repr(keep)) > limit and keep:
        keep = keep[:-1]
    return f"{keep!r}... ({len(text)} characters)"
