"""The binary FBX 7.4 container: a tree of named records with typed properties, to bytes.

Written by hand because no pip-installable library writes FBX (``../shared/FBX.md``: the
Autodesk SDK is not on PyPI, ufbx reads only, assimp's binary FBX export does not read back,
and Blender's writer lives inside Blender's GPL add-on and resamples every frame). The
container is small and fully specified by what readers check:

* a 27-byte header: ``Kaydara FBX Binary`` + two spaces + NUL, ``0x1A 0x00``, the version
  (uint32, 7400);
* records: ``end_offset`` (uint32, absolute file offset of the record's end: FBX 7.4 uses
  32-bit offsets, 7.5 and later 64-bit), number of properties (uint32), byte length of the
  properties (uint32), name length (uint8) and name, the properties, then the nested records
  closed by a 13-byte null record;
* property codes: ``C`` bool, ``Y`` int16, ``I`` int32, ``L`` int64, ``F`` float32,
  ``D`` float64, ``S`` string and ``R`` raw bytes (uint32 length first), and arrays ``b i l f
  d`` (uint32 count, uint32 encoding 0 = plain, uint32 byte length, little-endian data);
* the top-level list closed by a null record, then the footer: a 16-byte footer code, four
  zero bytes, zero padding to a 16-byte boundary, the version, 120 zero bytes and a fixed
  16-byte magic.

The ``FileId``, ``CreationTime`` and footer code are the fixed triple Blender's exporter writes
(a creation time of 1970-01-01 10:00; its source says the SDK's readers check the three against
each other), so no clock goes into the file and the same keys give the same bytes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CREATION_TIME", "FILE_ID", "Node", "encode"]

VERSION = 7400
_HEADER = b"Kaydara FBX Binary  \x00\x1a\x00"
_NULL_RECORD = b"\x00" * 13  # three uint32 and an empty name
#: ``FileId``, ``CreationTime`` and the footer code that go together (see the module notes).
FILE_ID = b"\x28\xb3\x2a\xeb\xb6\x24\xcc\xc2\xbf\xc8\xb0\x2a\xa9\x2b\xfc\xf1"
CREATION_TIME = "1970-01-01 10:00:00:000"
_FOOTER_CODE = b"\xfa\xbc\xab\x09\xd0\xc8\xd4\x66\xb1\x76\xfb\x83\x1c\xf7\x26\x7e"
_FOOTER_MAGIC = b"\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b"
# Records the FBX SDK always closes with a null record, even without children.
_ALWAYS_CLOSED = {"AnimationStack", "AnimationLayer"}

_SCALARS = {"C": "<?", "Y": "<h", "I": "<i", "L": "<q", "F": "<f", "D": "<d"}
_ARRAYS = {"b": "<u1", "i": "<i4", "l": "<i8", "f": "<f4", "d": "<f8"}


@dataclass
class Node:
    """One FBX record.

    Attributes
    ----------
    name : str
        The record's name, e.g. ``"Model"`` (ASCII, under 256 bytes).
    props : list of (str, object)
        ``(code, value)`` pairs: a scalar code of ``C Y I L F D`` with a number, ``S`` with a
        str (UTF-8) or bytes, ``R`` with bytes, or an array code of ``b i l f d`` with an
        array_like.
    children : list of Node
    """

    name: str
    props: list[tuple[str, object]] = field(default_factory=list)
    children: list[Node] = field(default_factory=list)

    def add(self, name: str, *props: tuple[str, object]) -> Node:
        """Append a child record with these properties; returns it."""
        child = Node(name, list(props))
        self.children.append(child)
        return child


def _prop(code: str, value) -> bytes:
    if code in _SCALARS:
        return code.encode() + struct.pack(_SCALARS[code], value)
    if code in ("S", "R"):
        data = value.encode("utf-8") if isinstance(value, str) else bytes(value)
        return code.encode() + struct.pack("<I", len(data)) + data
    if code in _ARRAYS:
        a = np.ascontiguousarray(value, dtype=_ARRAYS[code]).ravel()
        data = a.tobytes()
        return code.encode() + struct.pack("<III", a.size, 0, len(data)) + data
    raise ValueError(f"unknown FBX property code {code!r}")


def _write(out: bytearray, node: Node) -> None:
    start = len(out)
    name = node.name.encode("ascii")
    if len(name) > 255:
        raise ValueError(f"FBX record name too long: {node.name!r}")
    out += b"\x00" * 12  # end offset, property count and length: filled in below
    out.append(len(name))
    out += name
    props_start = len(out)
    for code, value in node.props:
        out += _prop(code, value)
    props_length = len(out) - props_start
    if node.children or not node.props or node.name in _ALWAYS_CLOSED:
        for child in node.children:
            _write(out, child)
        out += _NULL_RECORD
    if len(out) > 0xFFFFFFFF:
        raise ValueError("FBX 7.4 files are limited to 4 GiB")
    struct.pack_into("<III", out, start, len(out), len(node.props), props_length)


def encode(top: list[Node]) -> bytes:
    """The bytes of a binary FBX 7.4 file holding the top-level records ``top``."""
    out = bytearray(_HEADER)
    out += struct.pack("<I", VERSION)
    for node in top:
        _write(out, node)
    out += _NULL_RECORD
    out += _FOOTER_CODE
    out += b"\x00" * 4
    out += b"\x00" * (16 - len(out) % 16)  # a full 16 when already aligned, as the SDK writes
    out += struct.pack("<I", VERSION)
    out += b"\x00" * 120
    out += _FOOTER_MAGIC
    return bytes(out)
