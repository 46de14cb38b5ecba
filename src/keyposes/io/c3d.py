"""C3D marker trajectories, read with ``ezc3d``.

The 512-byte header and the processor type are checked here first (with byte offsets in
the errors) because ezc3d's own messages name neither the file nor the place; then
ezc3d decodes the frames (Intel, DEC/VAX and MIPS; scaled 16-bit integers or floats)
and the result is checked against the frame count the header declares, since ezc3d
returns a short read without complaint when a file is cut off.

See ``docs/formats.md`` for why ezc3d rather than the pure-Python ``c3d`` package.
"""

from __future__ import annotations

import math
import os
import struct

import numpy as np

from keyposes.errors import FormatError
from keyposes.motion import Motion

__all__ = ["read_c3d"]

_PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}


def _header(path: str) -> dict:
    """Facts of the 512-byte header and the parameter section's processor byte."""
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            head = fh.read(512)
            if len(head) < 512:
                raise FormatError(
                    f"file is {size} bytes, expected at least the 512-byte C3D header", path=path
                )
            param_block = head[0]
            if head[1] != 0x50:
                raise FormatError(
                    f"byte offset 1 holds 0x{head[1]:02x}, expected 0x50 (the C3D key): not a C3D file",
                    path=path,
                )
            if param_block < 2:
                raise FormatError(
                    f"byte offset 0: parameter section at block {param_block}, expected block 2 or later",
                    path=path,
                )
            param_offset = (param_block - 1) * 512
            fh.seek(param_offset)
            param_head = fh.read(4)
    except FileNotFoundError:
        raise FormatError("no such file", path=path) from None
    except IsADirectoryError:
        raise FormatError("is a directory, expected a C3D file", path=path) from None
    if len(param_head) < 4:
        raise FormatError(
            f"file ends at byte {size}, before the parameter section at byte offset {param_offset}",
            path=path,
        )
    processor = param_head[3]
    if processor not in _PROCESSORS:
        raise FormatError(
            f"byte offset {param_offset + 3}: processor type {processor}, expected 84 (Intel), "
            "85 (DEC) or 86 (MIPS)",
            path=path,
        )
    endian = ">" if processor == 86 else "<"
    n_points, n_analog, first, last = struct.unpack(endian + "4H", head[2:10])
    data_start = struct.unpack(endian + "H", head[16:18])[0]
    # The sign of the scale factor says integer (positive) or float (negative) storage.
    # Its sign bit sits in byte 13 for DEC floats (16-bit words swapped), 15 for IEEE
    # little-endian, 12 for big-endian.
    sign_byte = {84: 15, 85: 13, 86: 12}[processor]
    is_float = bool(head[sign_byte] & 0x80)
    return {
        "size": size,
        "processor": _PROCESSORS[processor],
        "n_points": n_points,
        "n_analog": n_analog,
        "first_frame": first,
        "last_frame": last,
        "data_start": data_start,
        "is_float": is_float,
    }


def read_c3d(path, *, length_unit=None) -> Motion:
    """Read the marker trajectories of a C3D file.

    Parameters
    ----------
    path : str or path-like
        The ``.c3d`` file (Intel, DEC/VAX or MIPS processor type; integer or float storage).
    length_unit : str or float, optional
        Overrides the unit named by the ``POINT:UNITS`` parameter: a key of
        :data:`keyposes.units.UNITS` or a number of centimetres per unit.

    Returns
    -------
    Motion
        ``skeleton=None``, ``format="c3d"``; ``values`` of shape (n_frames, 3 n_markers),
        columns ``x, y, z`` of each marker in turn, in the file's unit (mm usually, so
        ``cm_per_unit`` 0.1), NaN where a marker is missing; ``markers`` the labels;
        ``frame_time = 1 / POINT:RATE`` s. ``meta`` holds ``gaps`` (marker -> number of
        missing frames), ``longest_gap`` (marker -> longest run of missing frames),
        ``missing_total``, ``first_frame``, ``processor``, ``storage``.

    Notes
    -----
    A sample is missing when its residual is negative (the C3D convention, which ezc3d
    turns into NaN), when it is not finite, or when x, y and z are all exactly 0
    (what several exporters write for an unseen marker instead of a residual of -1).

    Raises
    ------
    FormatError
        Naming the file and the byte offset or what is wrong, for a file that is not C3D,
        is cut off, or has no usable point data.
    """
    import ezc3d

    from keyposes.units import UNITS, resolve_length_unit

    path = os.fspath(path)
    head = _header(path)
    try:
        c = ezc3d.c3d(path)
    except (OSError, RuntimeError, ValueError, IndexError, MemoryError) as exc:
        raise FormatError(f"not a readable C3D file ({head['processor']} header): {exc}", path=path) from None
    params = c["parameters"]
    point = params.get("POINT", {})
    points = np.asarray(c["data"]["points"], dtype=np.float64)  # (4, n_markers, n_frames)
    n_markers, n_frames = points.shape[1], points.shape[2]
    if n_markers == 0:
        raise FormatError("the file holds no 3-D points (POINT:USED is 0)", path=path)

    declared = head["last_frame"] - head["first_frame"] + 1
    frames_param = _param(point, "FRAMES")
    if frames_param is not None and int(frames_param) > 0xFFFF:
        declared = int(frames_param)  # the 16-bit header word cannot hold the count
    value_bytes = 4 if head["is_float"] else 2
    frame_bytes = (4 * head["n_points"] + head["n_analog"]) * value_bytes
    data_offset = (max(head["data_start"], 1) - 1) * 512
    expected_end = data_offset + declared * frame_bytes
    if n_frames < declared or head["size"] < expected_end:
        whole = max(0, (head["size"] - data_offset) // frame_bytes) if frame_bytes else 0
        raise FormatError(
            f"file ends at byte {head['size']}, inside frame {min(whole, declared)} of the {declared} the "
            f"header declares (frame data start at byte offset {data_offset}, {frame_bytes} bytes each)",
            path=path,
        )

    residuals = np.asarray(c["data"]["meta_points"]["residuals"], dtype=np.float64)[0]  # (n_markers, n_frames)
    xyz = np.transpose(points[:3], (2, 1, 0))  # (n_frames, n_markers, 3)
    missing = (
        (residuals.T < 0)
        | ~np.isfinite(xyz).all(axis=2)
        | (xyz == 0).all(axis=2)
    )
    xyz = np.where(missing[:, :, None], np.nan, xyz)
    values = xyz.reshape(n_frames, 3 * n_markers)

    # Files with more than 255 markers continue the labels in LABELS2, LABELS3, ...
    labels = list(_param(point, "LABELS", all_values=True) or [])
    k = 2
    while (more := _param(point, f"LABELS{k}", all_values=True)) is not None:
        labels += more
        k += 1
    markers = tuple(_unique_labels(labels, n_markers))
    rate = _param(point, "RATE")
    rate = float(rate) if rate is not None else float(c["header"]["points"]["frame_rate"])
    if not (rate > 0 and math.isfinite(rate)):
        raise FormatError(f"POINT:RATE is {rate}, expected a positive frame rate in Hz", path=path)

    units_param = _param(point, "UNITS")
    units_text = str(units_param).strip().lower() if units_param is not None else ""
    if length_unit is not None:
        unit, cm_per_unit = resolve_length_unit(length_unit, path=path)
    elif units_text in UNITS:
        unit, cm_per_unit = units_text, UNITS[units_text]
    elif units_text in ("", "millimeters", "millimetres"):
        # POINT:UNITS absent (or spelled out): millimetres is what capture systems write.
        unit, cm_per_unit = "mm", UNITS["mm"]
    else:
        unit, cm_per_unit = "unknown", 1.0

    n_missing = missing.sum(axis=0)
    return Motion(
        values=values,
        frame_time=1.0 / rate,
        skeleton=None,
        channel_names=tuple(f"{m}.{axis}" for m in markers for axis in "XYZ"),
        source=path,
        format="c3d",
        length_unit=unit,
        cm_per_unit=cm_per_unit,
        reference_frame=None,
        markers=markers,
        meta={
            "gaps": {m: int(k) for m, k in zip(markers, n_missing)},
            "longest_gap": {m: _longest_run(missing[:, i]) for i, m in enumerate(markers)},
            "missing_total": int(n_missing.sum()),
            "first_frame": head["first_frame"],
            "processor": head["processor"],
            "storage": "float32" if head["is_float"] else "scaled int16",
            "units_param": units_text or None,
            "rate_hz": rate,
        },
    )


def _param(group, name, *, all_values=False):
    entry = group.get(name)
    if entry is None:
        return None
    value = entry.get("value")
    if value is None or len(value) == 0:
        return None
    return list(value) if all_values else value[0]


def _unique_labels(labels, n_markers):
    names, seen = [], set()
    for i in range(n_markers):
        base = str(labels[i]).strip() if i < len(labels) else ""
        name = base or f"M{i + 1:03d}"
        # Repeated labels would make "Marker.X" column names ambiguous.
        k = 2
        while name in seen:
            name = f"{base or 'M'}_{k}"
            k += 1
        seen.add(name)
        names.append(name)
    return names


def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    padded = np.concatenate([[0], mask.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return int((edges[1::2] - edges[0::2]).max())
