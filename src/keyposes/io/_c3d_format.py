"""Decoding of the C3D layout from bytes: header, parameter section, point frames.

Written by hand with NumPy rather than handing the file to ezc3d, because ezc3d (1.7.2)
segfaults on two-byte patches in the parameter section, allocates without bound on
declared sizes it has not checked (BTKData ``sample18/bad_parameter_section.c3d`` and
``sample22/BKINtechnologies.c3d`` grew past 4.5 GB), refuses big-endian (MIPS/SGI) files
and reports in its own words. C3D is small and documented (c3d.org, "The C3D File Format
User Guide"): a 512-byte header, a linked list of group and parameter records, then frames
of scaled int16 or float32 values in one of three layouts (Intel little-endian, DEC/VAX
with word-swapped F-floats, MIPS big-endian). Every offset and size is checked against
the file length before it is used, so no input reads outside the bytes it has or
allocates more than its frames need; ezc3d stays in the tests as a cross-check.

Everything here works on an in-memory ``bytes`` and raises :class:`C3DLayoutError`
with the byte offset; :mod:`keyposes.io.c3d` adds the file name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["C3DLayoutError", "Parameter", "Layout", "parse_layout", "decode_points", "decode_floats"]

PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}
_TYPE_SIZES = {-1: 1, 1: 1, 2: 2, 4: 4}


class C3DLayoutError(Exception):
    """A structural problem at ``offset`` (0-based byte) of the file."""

    def __init__(self, message: str, offset: int):
        self.message = message
        self.offset = offset
        super().__init__(f"byte offset {offset}: {message}")


def decode_floats(raw: np.ndarray | bytes, processor: int) -> np.ndarray:
    """Decode 4-byte reals of a processor layout to float64.

    Parameters
    ----------
    raw : bytes or ndarray of uint8, length 4 n
    processor : int
        84 (Intel, IEEE little-endian), 85 (DEC/VAX F-float) or 86 (MIPS, IEEE big-endian).

    Returns
    -------
    ndarray of float64, shape (n,)
        For DEC, exactly the VAX value: a VAX F-float is
        ``(-1)^s * 0.1m * 2^(e - 128)`` with a hidden leading bit, stored as two
        little-endian 16-bit words, high word first. It has no infinities or NaNs;
        exponent 0 with the sign set is the VAX "reserved operand", decoded as NaN
        (so that callers refuse or drop it like any other non-finite value). IEEE
        signalling NaNs come back as quiet NaNs, without a warning.
    """
    buf = np.frombuffer(raw, dtype=np.uint8) if isinstance(raw, bytes | bytearray | memoryview) else raw
    if processor in (84, 86):
        # A signalling NaN makes the float32 -> float64 cast raise the "invalid" flag (a
        # RuntimeWarning); it decodes to a quiet NaN, which is what a gap is meant to be.
        with np.errstate(invalid="ignore"):
            return buf.view("<f4" if processor == 84 else ">f4").astype(np.float64)
    words = buf.view("<u2").reshape(-1, 2).astype(np.uint32)
    bits = (words[:, 0] << 16) | words[:, 1]  # high word first
    sign = (bits >> 31).astype(bool)
    exponent = ((bits >> 23) & 0xFF).astype(np.int64)
    mantissa = (bits & 0x7FFFFF).astype(np.float64)
    # Fraction 0.1mmm... in binary = (2^23 + m) / 2^24; value = fraction * 2^(e - 128).
    value = np.ldexp((mantissa + 8388608.0) / 16777216.0, (exponent - 128).astype(np.int32))
    value = np.where(exponent == 0, np.where(sign, np.nan, 0.0), value)
    return np.where(sign, -value, value)


@dataclass
class Parameter:
    """One parameter record: where its data lie, not yet decoded."""

    type: int  # -1 char, 1 byte, 2 int16, 4 real
    dims: tuple[int, ...]
    offset: int  # first data byte
    data: bytes = field(repr=False)

    def numbers(self, processor: int) -> np.ndarray:
        """All values as float64 (int16 signed, bytes unsigned, reals per processor)."""
        if self.type == 4:
            return decode_floats(self.data, processor)
        if self.type == 2:
            return np.frombuffer(self.data, dtype=">i2" if processor == 86 else "<i2").astype(np.float64)
        return np.frombuffer(self.data, dtype=np.uint8).astype(np.float64)

    def strings(self) -> list[str]:
        """A char parameter as its strings (first dimension = length), trailing blanks removed."""
        if self.type != -1:
            return []
        if not self.dims:
            return [_text(self.data)]
        width = self.dims[0]
        if width == 0:
            return []
        return [_text(self.data[i : i + width]) for i in range(0, len(self.data), width)]


def _int8(byte: int) -> int:
    return byte - 256 if byte >= 128 else byte


def _text(raw: bytes) -> str:
    return raw.decode("latin-1").replace("\x00", " ").strip()


@dataclass
class Layout:
    """What the header and the parameter section say, with the byte offsets used."""

    size: int
    processor: int
    param_offset: int
    header: dict[str, int]  # the 16-bit words: n_points, n_analog_words, first/last_frame, data_start, ...
    header_scale: float
    header_rate: float
    params: dict[str, dict[str, Parameter]]
    notes: list[tuple[int, str]]  # (byte offset, what was repaired or skipped)

    @property
    def endian(self) -> str:
        return ">" if self.processor == 86 else "<"

    def param(self, group: str, name: str) -> Parameter | None:
        return self.params.get(group, {}).get(name)


def parse_layout(data: bytes) -> Layout:
    """Check and decode the header and the parameter section.

    Parameters
    ----------
    data : bytes
        The whole file.

    Returns
    -------
    Layout

    Raises
    ------
    C3DLayoutError
        For a file too short for its header, a wrong key byte, a parameter section outside
        the file or an unknown processor type. A damaged record (one that runs past the
        section, has an unknown data type, or links where no record starts) ends the walk,
        with a note in ``Layout.notes``: the frames are then read as the header and the
        records before it describe them, and checked against the file length as always.
    """
    size = len(data)
    if size < 512:
        raise C3DLayoutError(f"the file is {size} bytes, shorter than the 512-byte C3D header", 0)
    if data[1] != 0x50:
        raise C3DLayoutError(f"holds 0x{data[1]:02x}, expected 0x50 (the C3D key): not a C3D file", 1)
    block = data[0]
    if block < 2:
        raise C3DLayoutError(f"parameter section at block {block}, expected block 2 or later", 0)
    param_offset = (block - 1) * 512
    if param_offset + 4 > size:
        raise C3DLayoutError(
            f"the parameter section (block {block}) starts beyond the end of the file ({size} bytes)", 0
        )
    processor = data[param_offset + 3]
    if processor not in PROCESSORS:
        raise C3DLayoutError(
            f"processor type {processor}, expected 84 (Intel), 85 (DEC) or 86 (MIPS)", param_offset + 3
        )
    e = ">" if processor == 86 else "<"
    words = np.frombuffer(data, dtype=e + "u2", count=10, offset=2)
    reals = decode_floats(data[12:16] + data[20:24], processor)
    header = {
        "n_points": int(words[0]),
        "n_analog_words": int(words[1]),
        "first_frame": int(words[2]),
        "last_frame": int(words[3]),
        "data_start": int(words[7]),
        "analog_per_frame": int(words[8]),
    }
    data_offset = (header["data_start"] - 1) * 512
    bound = data_offset if data_offset > param_offset else size
    notes: list[tuple[int, str]] = []
    params = _parameters(data, param_offset + 4, processor, min(bound, size), notes)
    return Layout(size, processor, param_offset, header, float(reals[0]), float(reals[1]), params, notes)


def _parameters(
    data: bytes, pos: int, processor: int, bound: int, notes: list[tuple[int, str]]
) -> dict[str, dict[str, Parameter]]:
    """Walk the linked records below ``bound``; every read is bounded and the walk only goes forward.

    A record's link should land where the record ends. Where it does not, the link is
    followed if a well-formed record (or the terminator) lies there, else the record that
    starts where this one ends, else the walk stops and ``notes`` says where: the c3d.org
    SGI samples (``sample02/sgi_*.c3d``) hold one byte-swapped link, and
    ``sample18/bad_parameter_section.c3d`` ends in a record that links one byte backwards
    (the one ezc3d loops on, allocating without end).
    """
    e = ">" if processor == 86 else "<"
    group_names: dict[int, str] = {}
    raw: dict[int, dict[str, Parameter]] = {}

    def stop(at: int, what: str) -> None:
        notes.append((at, f"{what}: the parameter section is damaged here; read the records before it"))

    while pos + 2 <= bound:
        n_name = abs(_int8(data[pos]))  # negative: a locked record
        gid = _int8(data[pos + 1])  # negative: a group; positive: a parameter of that group
        if n_name == 0 or gid == 0:
            break  # a zero name length (or group 0) ends the section
        if pos + 4 + n_name > bound:
            stop(pos, "a record runs past the end of the parameter section")
            break
        name = data[pos + 2 : pos + 2 + n_name].decode("latin-1").strip().upper()
        link_at = pos + 2 + n_name
        link = int(np.frombuffer(data, dtype=e + "i2", count=1, offset=link_at)[0])
        body = link_at + 2
        if gid < 0:
            group_names[-gid] = name
            end = body
        else:
            ptype = _int8(data[body]) if body < bound else 0
            n_dims = data[body + 1] if body + 1 < bound else 0
            if ptype not in _TYPE_SIZES or n_dims > 7:
                stop(
                    body,
                    f"parameter {name!r} has data type {ptype} and {n_dims} dimensions "
                    "(expected type -1, 1, 2 or 4 and at most 7 dimensions)",
                )
                break
            dims = tuple(data[body + 2 : body + 2 + n_dims])
            n_bytes = _TYPE_SIZES[ptype] * math.prod(dims)
            start = body + 2 + n_dims
            if start + n_bytes > bound:
                stop(
                    start,
                    f"the {n_bytes} data bytes of parameter {name!r} run past the end of the parameter "
                    f"section (byte offset {bound})",
                )
                break
            raw.setdefault(gid, {})[name] = Parameter(ptype, dims, start, data[start : start + n_bytes])
            end = start + n_bytes
        natural = end + 1 + data[end] if end < bound else None  # past the description
        if link == 0:
            break  # the last record
        target = link_at + link
        if target == natural or (target > pos and _record_fits(data, target, bound)):
            pos = target
        elif natural is not None and natural > pos and _record_fits(data, natural, bound):
            notes.append((link_at, f"the link of record {name!r} is wrong ({link}); read on where the record ends"))
            pos = natural
        else:
            stop(link_at, f"record {name!r} links to byte offset {target}, where no record starts")
            break
    named: dict[str, dict[str, Parameter]] = {}
    for gid, group in raw.items():
        named.setdefault(group_names.get(gid, f"#{gid}"), {}).update(group)
    return named


_NAME_BYTES = frozenset(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_ -")


def _record_fits(data: bytes, pos: int, bound: int) -> bool:
    """Whether a terminator or a record with a well-formed name starts at ``pos``."""
    if pos + 2 > bound:
        return False
    n_name = abs(_int8(data[pos]))
    if n_name == 0:
        return True
    name = data[pos + 2 : pos + 2 + n_name]
    return _int8(data[pos + 1]) != 0 and pos + 4 + n_name <= bound and all(b in _NAME_BYTES for b in name)


def decode_points(
    data: bytes, processor: int, offset: int, n_frames: int, n_points: int, frame_words: int, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """Decode the point samples of ``n_frames`` frames.

    Parameters
    ----------
    data : bytes
        The whole file; the caller has checked that
        ``offset + n_frames * frame_words * value_bytes <= len(data)``.
    processor : int
        84, 85 or 86.
    offset : int
        Byte offset of the first frame.
    n_frames, n_points : int
    frame_words : int
        Values per frame: 4 per point, then the analog samples (skipped).
    scale : float
        ``POINT:SCALE``: positive for scaled int16 storage (units per count), negative
        for float32 storage (values stored in units).

    Returns
    -------
    xyz : ndarray of float64, shape (n_frames, n_points, 3)
        In the file's unit.
    invalid : ndarray of bool, shape (n_frames, n_points)
        The fourth word is negative: the C3D mark of a missing sample (for float storage the
        sign of the real, which is also the sign of its high 16-bit half, as ezc3d reads it).
    """
    if scale > 0:
        e = ">" if processor == 86 else "<"
        words = np.frombuffer(data, dtype=e + "i2", count=n_frames * frame_words, offset=offset)
        frames = words.reshape(n_frames, frame_words)[:, : 4 * n_points].reshape(n_frames, n_points, 4)
        xyz = frames[:, :, :3].astype(np.float64) * scale
        invalid = frames[:, :, 3] < 0
        return xyz, invalid
    raw = np.frombuffer(data, dtype=np.uint8, count=n_frames * frame_words * 4, offset=offset)
    block = raw.reshape(n_frames, frame_words * 4)[:, : 16 * n_points]
    values = decode_floats(np.ascontiguousarray(block).reshape(-1), processor).reshape(n_frames, n_points, 4)
    # The sign bit of a real: IEEE little-endian in its last byte, big-endian in its first,
    # DEC in its second (the high 16-bit word comes first, little-endian).
    sign_byte = {84: 3, 85: 1, 86: 0}[processor]
    fourth = block.reshape(n_frames, n_points, 4, 4)[:, :, 3, sign_byte]
    invalid = (fourth & 0x80).astype(bool)
    return values[:, :, :3], invalid
