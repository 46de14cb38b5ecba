"""The FBX container (binary and ASCII node trees), decoded by keyposes itself.

The ufbx engine (:mod:`keyposes.io._fbx_engine`) evaluates the scene, but its binding gives
no frame rate, unit or axes, so keyposes reads those few properties here. The container is
simple enough to decode completely and checking it here first means most malformed files
are refused in this process with a byte offset (binary) or a line (ASCII) before the
compiled reader sees them.

Binary FBX (7.x, and 6.x/5.x binary): a 27-byte header (``Kaydara FBX Binary  \\0``,
``0x1a 0x00``, a uint32 version), then node records: end offset, property count, property
bytes (uint32 each before version 7500, uint64 from 7500), a name of up to 255 bytes, the
properties (``Y C B Z I F D L`` scalars, ``f d l i b c`` arrays, raw-or-zlib, ``S R`` byte
strings), then child records closed by an all-zero record. ASCII FBX: ``Name: value, value
{ children }`` with ``;`` comments and ``*N { a: ... }`` arrays (7.x).

No Python library reads the container (Blender's ``io_scene_fbx.parse_fbx`` is GPL and
binary-only; the others are engines with a Python surface over a C library), and the
format is small: hand-written here, with an explicit stack (no recursion), every size
checked against the bytes left before anything is allocated, and zlib arrays inflated
with a bound.
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

__all__ = ["FBXNode", "ContainerError", "parse", "is_binary", "MAGIC"]

MAGIC = b"Kaydara FBX Binary  \x00"
MAX_DEPTH = 256
_ARRAY_TYPES = {"f": "<f4", "d": "<f8", "l": "<i8", "i": "<i4", "b": "u1", "c": "u1"}
# "C" is the FBX SDK's boolean (a byte); Blender's writer also uses "B" (bool) and "Z" (int8)
_SCALARS = {"Y": "<h", "C": "B", "B": "B", "Z": "<b", "I": "<i", "F": "<f", "D": "<d", "L": "<q"}


class ContainerError(ValueError):
    """Malformed container: ``where`` is a byte offset (binary) or a 1-based line (ASCII)."""

    def __init__(self, message: str, *, offset: int | None = None, line: int | None = None):
        super().__init__(message)
        self.message = message
        self.offset = offset
        self.line = line


@dataclass
class FBXNode:
    """One node record: its name, its properties (scalars, ``bytes`` or NumPy arrays), children."""

    name: str
    props: list = field(default_factory=list)
    children: list[FBXNode] = field(default_factory=list)

    def find(self, name: str) -> FBXNode | None:
        """The first child called ``name``, or None."""
        for c in self.children:
            if c.name == name:
                return c
        return None

    def find_all(self, name: str) -> list[FBXNode]:
        return [c for c in self.children if c.name == name]


def is_binary(data: bytes) -> bool:
    return data[: len(MAGIC)] == MAGIC


def parse(data: bytes, *, arrays: bool = True) -> tuple[int | None, FBXNode]:
    """Decode a whole FBX file.

    Parameters
    ----------
    data : bytes
        The file.
    arrays : bool, default True
        Decode array properties into NumPy arrays; with False (a check of the layout only)
        they are checked and kept as ``None``.

    Returns
    -------
    (version, root)
        The header's version for binary files (e.g. 7400), ``None`` for ASCII (its
        ``FBXHeaderExtension`` holds it); a root node holding the top-level records.

    Raises
    ------
    ContainerError
        With the byte offset or line of the first problem.
    """
    if is_binary(data):
        return _parse_binary(data, arrays)
    return None, _parse_ascii(data)


# --- binary ---------------------------------------------------------------------------------


def _parse_binary(data: bytes, arrays: bool) -> tuple[int, FBXNode]:
    n = len(data)
    if n < 27:
        raise ContainerError(f"binary FBX header cut off ({n} bytes, expected 27)", offset=n)
    if data[21:23] != b"\x1a\x00":
        raise ContainerError("binary FBX header: bytes 21-22 are not 0x1a 0x00", offset=21)
    version = struct.unpack_from("<I", data, 23)[0]
    if not 2000 <= version < 100000:
        raise ContainerError(f"binary FBX version {version} is not one of FBX 2.0 to 7.x", offset=23)
    wide = version >= 7500
    head = struct.Struct("<QQQB" if wide else "<IIIB")
    null_len = 25 if wide else 13
    root = FBXNode("")
    # stack of (node, end offset of its record); the root's end is the end of the data
    stack: list[tuple[FBXNode, int]] = [(root, n)]
    pos = 27
    while True:
        parent, end = stack[-1]
        if pos + head.size > end:
            if parent is root:
                break  # the top level may end without a null record (footer or end of file)
            raise ContainerError(f"record of {parent.name!r} ends inside its children", offset=pos)
        end_offset, n_props, props_len, name_len = head.unpack_from(data, pos)
        if end_offset == 0:
            if n_props or props_len or name_len:
                raise ContainerError("malformed null record", offset=pos)
            if parent is root:
                break  # the end of the top level; a footer follows
            pos += null_len
            if pos != end:
                raise ContainerError(f"children of {parent.name!r} end at {pos}, record says {end}", offset=pos)
            stack.pop()
            continue
        start = pos
        pos += head.size
        if end_offset > end or end_offset < pos + name_len + props_len:
            raise ContainerError(f"record end {end_offset} outside its parent (ends at {end})", offset=start)
        name = data[pos : pos + name_len].decode("latin-1")
        pos += name_len
        props_end = pos + props_len
        node = FBXNode(name)
        for _ in range(n_props):
            value, pos = _binary_prop(data, pos, props_end, arrays)
            node.props.append(value)
        if pos != props_end:
            raise ContainerError(f"{name!r}: properties take {pos - start} bytes, record says {props_len}", offset=pos)
        parent.children.append(node)
        if pos == end_offset:
            continue  # no children
        if len(stack) > MAX_DEPTH:
            raise ContainerError(f"records nested more than {MAX_DEPTH} deep", offset=start)
        if end_offset - pos < null_len:
            raise ContainerError(f"{name!r}: children without their closing null record", offset=pos)
        stack.append((node, end_offset))
    if len(stack) > 1:
        raise ContainerError(f"file ends inside the record {stack[-1][0].name!r}", offset=pos)
    return version, root


def _binary_prop(data: bytes, pos: int, end: int, arrays: bool):
    if pos >= end:
        raise ContainerError("property list cut off", offset=pos)
    code = chr(data[pos])
    pos += 1
    if code in _SCALARS:
        fmt = _SCALARS[code]
        size = struct.calcsize(fmt)
        if pos + size > end:
            raise ContainerError(f"property {code} cut off", offset=pos)
        value = struct.unpack_from(fmt, data, pos)[0]
        if code in "FD" and not np.isfinite(value):
            raise ContainerError("non-finite number", offset=pos)
        return value, pos + size
    if code in "SR":
        if pos + 4 > end:
            raise ContainerError("string length cut off", offset=pos)
        length = struct.unpack_from("<I", data, pos)[0]
        pos += 4
        if pos + length > end:
            raise ContainerError(f"string of {length} bytes runs past its record", offset=pos)
        return bytes(data[pos : pos + length]), pos + length
    if code in _ARRAY_TYPES:
        if pos + 12 > end:
            raise ContainerError("array header cut off", offset=pos)
        count, encoding, length = struct.unpack_from("<III", data, pos)
        at = pos
        pos += 12
        if pos + length > end:
            raise ContainerError(f"array of {length} bytes runs past its record", offset=at)
        dtype = np.dtype(_ARRAY_TYPES[code])
        expected = count * dtype.itemsize
        raw = data[pos : pos + length]
        if encoding == 0:
            if length != expected:
                raise ContainerError(f"array of {count} {code} takes {expected} bytes, record says {length}", offset=at)
        elif encoding == 1:
            if not arrays:
                return None, pos + length
            try:
                z = zlib.decompressobj()
                raw = z.decompress(raw, expected + 1)
            except zlib.error as exc:
                raise ContainerError(f"compressed array does not inflate ({exc})", offset=at) from None
            if len(raw) != expected:
                raise ContainerError(f"compressed array inflates to {len(raw)} bytes, expected {expected}", offset=at)
        else:
            raise ContainerError(f"array encoding {encoding} (expected 0 raw or 1 zlib)", offset=at)
        if not arrays:
            return None, pos + length
        values = np.frombuffer(raw, dtype=dtype).copy()
        if code in "fd" and not np.isfinite(values).all():
            raise ContainerError("non-finite number in an array", offset=at)
        return values, pos + length
    raise ContainerError(f"unknown property type {code!r}", offset=pos - 1)


# --- ASCII ----------------------------------------------------------------------------------

_TOKEN = re.compile(
    rb"""(?P<ws>[ \t\r]+)|(?P<nl>\n)|(?P<comment>;[^\n]*)|(?P<string>"[^"\n]*")|(?P<key>[A-Za-z_][\w|\-]*\s*:)"""
    rb"""|(?P<open>\{)|(?P<close>\})|(?P<comma>,)|(?P<star>\*\d+)"""
    rb"""|(?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.]))|(?P<word>[A-Za-z_][\w]*)"""
)
_INT = re.compile(rb"[-+]?\d+\Z")


def _parse_ascii(data: bytes) -> FBXNode:
    if b"\x00" in data[:4096]:
        raise ContainerError("not an FBX file: neither the binary header nor ASCII text", offset=data.index(b"\x00"))
    root = FBXNode("")
    stack: list[FBXNode] = [root]
    line = 1
    current: FBXNode | None = None  # the node whose values are being read
    in_array = False
    pos, n = 0, len(data)
    match = _TOKEN.match
    while pos < n:
        m = match(data, pos)
        if m is None:
            snippet = data[pos : pos + 20].decode("latin-1", "replace")
            raise ContainerError(f"unexpected text {snippet!r}", line=line)
        kind = m.lastgroup
        text = m.group()
        pos = m.end()
        if kind == "ws" or kind == "comment":
            continue
        if kind == "nl":
            line += 1
            if current is not None and not in_array and not _continues(data, pos):
                current = None
            continue
        if (
            in_array
            and kind not in ("number", "comma", "close")
            and not (kind == "key" and text[:1] == b"a" and text[1:].strip() == b":")
        ):
            raise ContainerError(f"{text[:20].decode('latin-1', 'replace')!r} inside a number array", line=line)
        if kind == "key":
            name = text[:-1].strip().decode("latin-1")
            if in_array:
                continue  # the values of an array: `*N { a: 1,2,3 }`
            if current is not None and current.props and not in_array:
                current = None
            node = FBXNode(name)
            stack[-1].children.append(node)
            current = node
            continue
        if kind == "open":
            if current is None:
                raise ContainerError("'{' without a node name before it", line=line)
            if current.props and isinstance(current.props[-1], _ArrayMark):
                fast = _ascii_array(data, pos, current.props[-1].count, line)
                if fast is None:  # not a plain list of numbers: token by token, to name the problem
                    in_array = True
                    continue
                current.props[-1], pos, line = fast
                continue
            if len(stack) > MAX_DEPTH:
                raise ContainerError(f"nodes nested more than {MAX_DEPTH} deep", line=line)
            stack.append(current)
            current = None
            continue
        if kind == "close":
            if in_array:
                in_array = False
                assert current is not None
                mark = current.props[-1]
                values = np.asarray(mark.values, dtype=np.float64)
                if mark.count != len(values):
                    raise ContainerError(f"array declares {mark.count} values, holds {len(values)}", line=line)
                current.props[-1] = values
                continue
            if len(stack) == 1:
                raise ContainerError("'}' with no node open", line=line)
            stack.pop()
            current = None
            continue
        if current is None:
            if kind == "comma":
                continue
            raise ContainerError(f"value {text[:20].decode('latin-1', 'replace')!r} outside a node", line=line)
        if kind == "comma":
            continue
        if kind == "star":
            current.props.append(_ArrayMark(int(text[1:])))
            continue
        if kind == "string":
            value: object = text[1:-1]
        elif kind == "number":
            if len(text) > 40:
                raise ContainerError(f"a number of {len(text)} characters", line=line)
            value = int(text) if _INT.match(text) else float(text)
            if isinstance(value, float) and not np.isfinite(value):
                raise ContainerError(f"number {text[:20].decode()!r} is not finite", line=line)
        else:
            value = text.decode("latin-1")
        if in_array:
            current.props[-1].values.append(value)
        else:
            current.props.append(value)
    if in_array:
        raise ContainerError("file ends inside an array", line=line)
    if len(stack) > 1:
        raise ContainerError(f"file ends inside {stack[-1].name!r} (a '}}' is missing)", line=line)
    if not root.children:
        raise ContainerError("no FBX nodes in the file", line=line)
    return root


_NUM = rb"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
# unambiguous (a comma between numbers, possessive repeats): no backtracking on a long array
_ARRAY_BODY = re.compile(rb"\s*a\s*:\s*((?:" + _NUM + rb"(?:\s*,\s*" + _NUM + rb")*+)?+)\s*,?\s*\}")


def _ascii_array(data: bytes, pos: int, count: int, line: int):
    """``*N { a: v, v, ... }`` read in bulk from just after its ``{``: (values, position after
    the ``}``, line there), or None when it is not a plain list of finite numbers of at most 40
    characters (the token-by-token path then names what is wrong); a list of another length than
    ``count`` is refused here.

    Real ASCII files hold mesh arrays of millions of values; the regular expression checks the
    syntax and NumPy converts, instead of one Python step per value."""
    m = _ARRAY_BODY.match(data, pos)
    if m is None:
        return None
    body = m.group(1)
    tokens = body.replace(b"\n", b" ").split(b",")
    tokens = [t.strip() for t in tokens]
    if tokens and not tokens[-1]:
        tokens.pop()
    if any(len(t) > 40 or not t for t in tokens):
        return None
    end_line = line + data.count(b"\n", pos, m.end())
    if len(tokens) != count:
        raise ContainerError(f"array declares {count} values, holds {len(tokens)}", line=end_line)
    values = np.array(tokens, dtype=np.bytes_).astype(np.float64) if tokens else np.empty(0)
    if not np.isfinite(values).all():
        return None
    return values, m.end(), end_line


def _continues(data: bytes, pos: int) -> bool:
    """Whether the values of a node go on after a line break (a line that starts with ',' or
    a value continuing the list the previous line ended with a comma)."""
    i = pos
    while i < len(data) and data[i] in b" \t\r":
        i += 1
    if i < len(data) and data[i : i + 1] in (b",", b"{"):
        return True
    j = pos - 2
    while j >= 0 and data[j] in b" \t\r":
        j -= 1
    return j >= 0 and data[j : j + 1] == b","


class _ArrayMark:
    __slots__ = ("count", "values")

    def __init__(self, count: int):
        self.count = count
        self.values: list = []
