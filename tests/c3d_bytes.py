"""Assemble minimal C3D files byte by byte, in any processor layout, for the C3D tests.

Independent of keyposes' decoder (it encodes; keyposes decodes), so a round trip tests
both. Layout as in the C3D User Guide: a 512-byte header, the parameter section from
block 2 (4-byte preamble, then group and parameter records linked by 16-bit offsets),
then frames from the block ``data_start`` of 4 values per point plus analog samples.
"""

from __future__ import annotations

import struct

import numpy as np

PROC = {"intel": 84, "dec": 85, "mips": 86}


def real_bytes(values, processor: str) -> bytes:
    """float32 values in a processor's layout (DEC: VAX F-float, 4x the IEEE bits, words swapped)."""
    x = np.asarray(values, dtype=np.float32).reshape(-1)
    if processor == "mips":
        return x.astype(">f4").tobytes()
    if processor == "intel":
        return x.astype("<f4").tobytes()
    # VAX F = IEEE / 4 for the same bits (exponent bias 129 against 127, hidden bit as 0.1m),
    # so a normal float32 is its IEEE bits with the exponent raised by 2 (up to 1.7e38).
    bits = x.astype("<f4").view("<u4").astype(np.uint64)
    exponent = (bits >> 23) & 0xFF
    if ((exponent == 0) & (x != 0)).any() or (exponent > 253).any():
        raise ValueError("VAX F-float holds normal values of magnitude 2.9e-39 .. 1.7e38 only")
    vax = np.where(x == 0, 0, bits + (2 << 23)).astype(np.uint32)
    words = np.stack([vax >> 16, vax & 0xFFFF], axis=1).astype("<u2")  # high word first
    return words.tobytes()


def int16_bytes(values, processor: str) -> bytes:
    return np.asarray(values, dtype=np.int16).astype(">i2" if processor == "mips" else "<i2").tobytes()


def _record(name: str, gid: int, body: bytes, processor: str, desc: bytes = b"") -> bytes:
    n = name.encode()
    e = ">" if processor == "mips" else "<"
    tail = body + bytes([len(desc)]) + desc
    return bytes([len(n), gid & 0xFF]) + n + struct.pack(e + "h", len(tail) + 2) + tail


def param(name: str, gid: int, value, processor: str) -> bytes:
    """A parameter record: str -> char, list[str] -> char array, int -> int16, float -> real."""
    if isinstance(value, str):
        raw = value.encode()
        body = bytes([0xFF, 1, len(raw)]) + raw
    elif isinstance(value, list) and value and isinstance(value[0], str):
        width = max(len(v) for v in value)
        raw = b"".join(v.encode().ljust(width) for v in value)
        body = bytes([0xFF, 2, width, len(value)]) + raw
    elif isinstance(value, int):
        body = bytes([2, 0]) + int16_bytes([value], processor)
    else:
        body = bytes([4, 0]) + real_bytes([value], processor)
    return _record(name, gid, body, processor)


def build_c3d(
    points,
    *,
    processor: str = "intel",
    storage: str = "float",
    scale: float = 0.1,
    rate: float = 100.0,
    labels=None,
    units: str | None = "mm",
    residuals=None,
    header_frames: int | None = None,
    frames_param: int | None = None,
    analog_words: int = 0,
    extra_params: bytes = b"",
    used: int | None = None,
    numbers: dict | None = None,
) -> bytes:
    """A C3D file holding ``points`` (n_frames, n_points, 3).

    ``residuals`` (n_frames, n_points), negative = missing (default 0 everywhere).
    ``storage`` "float" writes float32 (scale stored negative), "int" scaled int16.
    ``header_frames`` / ``frames_param`` override what the header and POINT:FRAMES declare;
    ``analog_words`` zero-valued analog samples are appended to each frame.
    ``numbers`` replaces what a numeric parameter holds, by ``"GROUP:NAME"`` (``POINT:USED``,
    ``POINT:SCALE``, ``POINT:RATE``, ``POINT:FRAMES``, ``ANALOG:USED``, ``ANALOG:RATE``): an
    int is stored as int16, a float as a real (NaN and infinities included), so any count
    can be re-typed; the frames are still written for the real number of points.
    """
    pts = np.asarray(points, dtype=np.float64)
    n_frames, n_points = pts.shape[:2]
    res = np.zeros((n_frames, n_points)) if residuals is None else np.asarray(residuals, dtype=np.float64)
    stored_scale = -abs(scale) if storage == "float" else abs(scale)
    labels = labels if labels is not None else [f"P{i}" for i in range(n_points)]
    e = ">" if processor == "mips" else "<"

    given = dict(numbers or {})

    def number(key: str, default):
        return given.pop(key, default)

    records = _record("POINT", -1, b"", processor) + _record("ANALOG", -2, b"", processor)
    records += param("USED", 1, number("POINT:USED", n_points if used is None else used), processor)
    records += param("SCALE", 1, number("POINT:SCALE", float(stored_scale)), processor)
    records += param("RATE", 1, number("POINT:RATE", float(rate)), processor)
    records += param("FRAMES", 1, number("POINT:FRAMES", n_frames if frames_param is None else frames_param), processor)
    if labels:
        records += param("LABELS", 1, list(labels), processor)
    if units is not None:
        records += param("UNITS", 1, units, processor)
    records += param("USED", 2, number("ANALOG:USED", 1 if analog_words else 0), processor)
    records += param("RATE", 2, number("ANALOG:RATE", float(rate * analog_words)), processor)
    for key in list(given):  # any other POINT parameter (DATA_START, LONG_FRAMES, ...)
        group, name = key.split(":")
        if group != "POINT":
            raise ValueError(f"numbers: {key} is not a parameter this builder writes")
        records += param(name, 1, given.pop(key), processor)
    records += extra_params
    records += b"\x00\x00"  # terminator
    n_param_blocks = (4 + len(records) + 511) // 512
    section = bytes([1, 0x50, n_param_blocks, PROC[processor]]) + records
    section = section.ljust(n_param_blocks * 512, b"\x00")
    data_start = 2 + n_param_blocks

    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    last = n_frames if header_frames is None else header_frames
    header[2:10] = struct.pack(e + "4H", n_points, analog_words, 1, last)
    header[12:16] = real_bytes([stored_scale], processor)
    header[16:20] = struct.pack(e + "2H", data_start, max(analog_words, 1) if analog_words else 0)
    header[20:24] = real_bytes([rate], processor)

    if storage == "float":
        frame = np.concatenate([pts, res[:, :, None]], axis=2).reshape(n_frames, 4 * n_points)
        frame = np.concatenate([frame, np.zeros((n_frames, analog_words))], axis=1)
        body = real_bytes(frame, processor)
    else:
        counts = np.rint(pts / scale)
        frame = np.concatenate([counts, res[:, :, None]], axis=2).reshape(n_frames, 4 * n_points)
        frame = np.concatenate([frame, np.zeros((n_frames, analog_words))], axis=1)
        body = int16_bytes(frame, processor)
    return bytes(header) + section + body
