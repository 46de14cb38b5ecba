"""The motion block of a BVH file: parsed in bulk by :func:`numpy.loadtxt`, and only when that
fails scanned line by line to name the first bad line (:func:`_parse_motion`), with the warnings
for a block shorter or longer than its ``Frames:`` line. The header is :mod:`keyposes.io.bvh`'s.
"""

from __future__ import annotations

import warnings

import numpy as np

from keyposes.errors import FormatError
from keyposes.io._text import parse_float, quote

__all__ = ["ExtraMotionWarning", "TruncatedMotionWarning"]


class TruncatedMotionWarning(UserWarning):
    """A BVH file held fewer motion lines than its ``Frames:`` line declares.

    Emitted by ``read_bvh(..., allow_truncated=True)``, which then returns the frames
    that are there.
    """


class ExtraMotionWarning(UserWarning):
    """A BVH file held more motion lines than its ``Frames:`` line declares.

    The declared frames are read and the rest ignored, as assimp, Blender and bvhio do
    (assimp ships ``Boxing_Toes.bvh``: ``Frames: 3069`` over 3070 lines).
    """


def _last_line(lines: list[str]) -> int:
    """Number of the file's last line (a final newline does not start another)."""
    return len(lines) - 1 if len(lines) > 1 and lines[-1] == "" else len(lines)


def _parse_motion(lines, start, n_channels, n_declared, path, *, allow_truncated):
    """Values of shape (n_frames, n_channels) from ``lines[start:]``.

    Lines past the declared frames are not read; a warning says how many there were.
    """
    block = lines[start:]
    values: np.ndarray | None = None
    if _has_data(block):
        try:
            with warnings.catch_warnings():
                # An all-comment block makes loadtxt warn "input contained no data";
                # that case is handled below as zero frames.
                warnings.simplefilter("ignore", UserWarning)
                # Comment handling costs loadtxt a few percent; most files have none.
                comments = "#" if any("#" in line for line in block) else None
                values = np.loadtxt(block, dtype=np.float64, comments=comments, ndmin=2)
        except ValueError:
            values = None
    else:
        values = np.empty((0, n_channels))
    if values is not None and values.size == 0:
        values = np.empty((0, n_channels))
    # loadtxt reads only ASCII decimal literals (no underscores, no other digits) and
    # overflows 1e309 to inf, so a block it reads whole is valid once every value is finite.
    surplus = None
    if values is not None and values.shape[1] == n_channels and np.isfinite(values).all():
        if values.shape[0] > n_declared:
            surplus = (_nth_data_line(lines, start, n_declared), values.shape[0] - n_declared)
            values = values[:n_declared]
    else:
        # Slow path: find and name the first bad line, stopping at the declared count.
        values, surplus = _scan_motion(lines, start, n_channels, n_declared, path, allow_truncated=allow_truncated)
    if surplus is not None:
        first, count = surplus
        warnings.warn(
            f"{path}:{first}: 'Frames:' declares {n_declared} frames but {count} more motion "
            f"line{'s' if count != 1 else ''} follow{'s' if count == 1 else ''}; read the declared "
            f"{n_declared} and ignored the rest",
            ExtraMotionWarning,
            stacklevel=3,
        )
    if values.shape[0] < n_declared:
        message = f"'Frames:' declares {n_declared} frames but the file holds {values.shape[0]} motion lines"
        if not allow_truncated:
            raise FormatError(
                message + " (--allow-truncated, or allow_truncated=True in Python, reads them anyway)",
                path=path,
                line=_last_line(lines),
            )
        warnings.warn(
            f"{path}: {message}; reading the {values.shape[0]} frames present", TruncatedMotionWarning, stacklevel=3
        )
    return values


def _has_data(block: list[str]) -> bool:
    return any(_data_words(line) for line in block)


def _data_words(line: str) -> list[str]:
    # str.split() splits on the whitespace loadtxt splits on (Unicode spaces included), so
    # both paths agree on what a line's values are; the values themselves must be ASCII.
    return line.split("#", 1)[0].split()


def _nth_data_line(lines, start, n) -> int:
    """1-based line number of the data line with 0-based index ``n`` at or after ``start``."""
    seen = 0
    for i in range(start, len(lines)):
        if _data_words(lines[i]):
            if seen == n:
                return i + 1
            seen += 1
    return _last_line(lines)


def _scan_motion(lines, start, n_channels, n_declared, path, *, allow_truncated):
    """(values, surplus): surplus is (first surplus line, number of surplus lines) or None."""
    rows: list[list[float | None]] = []
    data = [i for i in range(start, len(lines)) if _data_words(lines[i])]
    last_data = data[-1] if data else -1
    for i in data:
        line = i + 1
        if len(rows) == n_declared:
            return np.array(rows, dtype=np.float64).reshape(-1, n_channels), (line, len(data) - n_declared)
        words = _data_words(lines[i])
        if len(words) != n_channels:
            cut_off = i == last_data and len(words) < n_channels and len(rows) < n_declared
            if cut_off and allow_truncated:
                # The cut-off last line of a truncated file: drop it, the caller warns.
                break
            hint = (
                (
                    " (the file looks cut off; --allow-truncated, or allow_truncated=True in Python, "
                    "reads the frames before it)"
                )
                if cut_off
                else ""
            )
            raise FormatError(
                f"expected {n_channels} values on motion line {len(rows) + 1}, found {len(words)}{hint}",
                path=path,
                line=line,
            )
        row = [parse_float(w) for w in words]
        if None in row:
            col = row.index(None)
            raise FormatError(
                f"value {col + 1} of motion line {len(rows) + 1} is {quote(words[col])}, "
                "expected a finite decimal number",
                path=path,
                line=line,
            )
        rows.append(row)
    return np.array(rows, dtype=np.float64).reshape(-1, n_channels), None
