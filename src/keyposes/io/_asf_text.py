"""The strict text layer of the Acclaim reader (:mod:`keyposes.io.asfamc`): the lines of an
ASF or AMC file with their numbers, numbers with the line they came from, and the ASF axis
orders as quaternions."""

from __future__ import annotations

import re

import numpy as np

from keyposes.errors import FormatError
from keyposes.io._text import line_of_offset, parse_float, quote, read_regular_file
from keyposes.rotations import euler_to_quat

__all__ = ["acclaim_quat", "axis_order", "floats_at", "text_lines"]

# Bytes no text file holds: C0 controls other than tab, line feed, vertical tab, form
# feed and carriage return (0x1a, the old DOS end-of-file mark, is tolerated), and DEL.
_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x19\x1b-\x1f\x7f]")


def text_lines(path, kind: str):
    """(lines, last): (1-based line number, stripped text) of non-blank, non-comment lines,
    and the number of the file's last line (named by errors about what the file lacks).

    ``kind`` ("ASF skeleton" or "AMC motion") names the expected content in errors. Binary
    content (a NUL or another control byte, or mostly non-ASCII bytes that are not UTF-8)
    is refused up front; other text that is not UTF-8 is read as Latin-1.
    """
    raw = read_regular_file(path, f"an {kind} file")
    expected = f"expected {kind} text"
    nul = raw.find(b"\0")
    if nul >= 0:
        raise FormatError(
            f"NUL byte at byte offset {nul}: this is a binary file, {expected}",
            path=str(path),
            line=line_of_offset(raw, nul),
        )
    control = _CONTROL.search(raw)
    if control:
        at = control.start()
        raise FormatError(
            f"control byte 0x{raw[at]:02x} at byte offset {at}: this is a binary file, {expected}",
            path=str(path),
            line=line_of_offset(raw, at),
        )
    try:
        text = raw.decode("ascii") if raw.isascii() else raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        high = len(raw) - len(raw.translate(None, bytes(range(0x80, 0x100))))
        if high > 0.2 * len(raw):
            raise FormatError(
                f"byte 0x{raw[exc.start]:02x} at byte offset {exc.start} is not UTF-8 text and "
                f"{100 * high / len(raw):.0f} % of the bytes are not ASCII: this is a binary file, {expected}",
                path=str(path),
                line=line_of_offset(raw, exc.start),
            ) from None
        text = raw.decode("latin-1")  # an 8-bit text file (e.g. an accented comment)
    # Lines end at LF, CRLF or a lone CR, numbered as an editor numbers them.
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    out = []
    split = text.split("\n")
    for n, raw_line in enumerate(split, start=1):
        s = raw_line.strip()
        if s and not s.startswith("#"):
            out.append((n, s))
    last = len(split) - 1 if len(split) > 1 and split[-1] == "" else len(split)
    return out, max(last, 1)


def floats_at(tokens, path, line, what, count=None):
    """The tokens as finite ASCII decimal numbers, shape (len(tokens),)."""
    if count is not None and len(tokens) != count:
        raise FormatError(f"expected {count} numbers for {what}, found {len(tokens)}", path=path, line=line)
    out = [parse_float(t) for t in tokens]
    if None in out:
        bad = tokens[out.index(None)]
        raise FormatError(f"expected finite decimal numbers for {what}, found {quote(bad)}", path=path, line=line)
    return np.array(out, dtype=np.float64)


def axis_order(token, path, line):
    t = token.upper()
    if len(t) != 3 or sorted(t) != ["X", "Y", "Z"]:
        raise FormatError(f"expected an axis order such as XYZ, found {quote(token)}", path=path, line=line)
    return t


def acclaim_quat(angles_xyz_deg, axis_order):
    """Rotation of angles about X, Y, Z applied in ``axis_order`` (first letter first).

    Applying X, then Y, then Z to column vectors is the matrix ``Rz @ Ry @ Rx``: intrinsic
    Euler in the reversed order.
    """
    a = np.asarray(angles_xyz_deg, dtype=np.float64)
    idx = ["XYZ".index(c) for c in reversed(axis_order)]
    return euler_to_quat(a[..., idx], axis_order[::-1])
