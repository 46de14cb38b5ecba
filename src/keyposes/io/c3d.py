"""C3D marker trajectories, decoded by keyposes itself (header, parameters, point frames).

The layout is decoded in :mod:`keyposes.io._c3d_format` with NumPy rather than by ezc3d:
ezc3d crashed the process on patched parameter bytes, grew past 4.5 GB on two small
c3d.org samples and refused big-endian files in its own words. Checking everything ezc3d
would read before it reads it would have meant decoding the parameter section anyway,
which is most of the work of reading C3D; a child process with a memory limit would
cost a process start per file and still give ezc3d's words. Decoding here reads every
processor type (Intel, DEC/VAX, MIPS/SGI) and storage (scaled int16, float32), bounds
every size by the file length before allocating, and names the byte offset in each
refusal. ezc3d stays as a cross-check in the tests: equal values on every corpus file
both read (see ``docs/formats.md``, C3D section).

Which count of frames is read: ``POINT:FRAMES`` (or ``POINT:LONG_FRAMES`` for more than
65535) when the file holds that many frames, else the header's ``last - first + 1``
when it does (c3d.org ``Dance.c3d`` declares 500 and holds the header's 499), as ezc3d
and the C3D User Guide ("the parameter is the one to use") do. When the file holds
fewer than both, it is read only if it ends exactly on a frame boundary (Optotrak's
writer leaves the planned 1149 frames in both places and writes the 29 it recorded),
with a :class:`C3DFrameCountWarning`; a file that ends inside a frame is cut off and
refused (``allow_truncated=True`` reads its whole frames, with the warning).
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from keyposes.errors import FormatError
from keyposes.io._c3d_format import PROCESSORS, C3DLayoutError, Layout, decode_points, parse_layout
from keyposes.io._limits import MAX_LENGTH_CM, first_too_long, frame_time_problem
from keyposes.io._text import read_regular_file
from keyposes.motion import Motion

__all__ = ["read_c3d", "C3DWarning", "C3DFrameCountWarning"]


class C3DWarning(UserWarning):
    """A C3D file read with a repair: a wrong record link, a truncated unit name, an unknown unit."""


class C3DFrameCountWarning(C3DWarning):
    """The file holds fewer frames than its header and ``POINT:FRAMES`` declare."""


# Unit names as exporters spell them; a truncated name (c3d.org sample15 writes "mete")
# is recognised when it is the start of exactly one of these, with a warning.
_UNIT_NAMES = {
    "mm": ("mm", "millimeter", "millimeters", "millimetre", "millimetres"),
    "cm": ("cm", "centimeter", "centimeters", "centimetre", "centimetres"),
    "m": ("m", "meter", "meters", "metre", "metres"),
    "in": ("in", "inch", "inches"),
}


def read_c3d(path, *, length_unit=None, allow_truncated: bool = False) -> Motion:
    """Read the marker trajectories of a C3D file.

    Parameters
    ----------
    path : str or path-like
        The ``.c3d`` file: Intel, DEC/VAX or MIPS/SGI processor type; scaled int16 or
        float32 storage.
    length_unit : str or float, optional
        Overrides the unit named by ``POINT:UNITS``: a key of :data:`keyposes.units.UNITS`
        or a number of centimetres per unit.
    allow_truncated : bool, default False
        Read the whole frames of a file cut off inside a frame, with a
        :class:`C3DFrameCountWarning`, instead of refusing it.

    Returns
    -------
    Motion
        ``skeleton=None``, ``format="c3d"``; ``values`` of shape (n_frames, 3 n_markers),
        columns ``x, y, z`` of each marker in turn, in the file's unit (mm usually, so
        ``cm_per_unit`` 0.1), NaN where a marker is missing; ``markers`` the labels;
        ``frame_time = 1 / POINT:RATE`` s. ``meta`` holds ``gaps`` (marker -> number of
        missing frames), ``longest_gap`` (marker -> longest run of missing frames),
        ``missing_total``, ``first_frame``, ``processor``, ``storage``, ``units_param``,
        ``rate_hz``, ``frames_declared`` (what the header and ``POINT:FRAMES`` say) and
        ``frames_source``.

    Notes
    -----
    A sample is missing when its fourth word (residual) is negative, the C3D mark; when
    x, y and z are all exactly 0 (what several exporters write for an unseen marker); or
    when a coordinate is not finite (float files whose writer puts NaN in a gap). Values
    never hold infinities: the result is finite or NaN.

    Raises
    ------
    FormatError
        Naming the file and the byte offset, for a file that is not C3D, is cut off, has
        no 3-D points, or holds a scale factor or rate that is zero or not finite.
    """
    path = os.fspath(path)
    data = read_regular_file(path, "a C3D file")
    try:
        layout = parse_layout(data)
        return _motion(layout, data, path, length_unit, allow_truncated)
    except C3DLayoutError as exc:
        raise FormatError(str(exc), path=path) from None


def _warn(path: str, offset: int, message: str, category: type[Warning] = C3DWarning) -> None:
    warnings.warn(f"{path}: byte offset {offset}: {message}", category, stacklevel=4)


def _first(layout: Layout, group: str, name: str) -> tuple[float, int] | None:
    """First value of a numeric parameter and the offset of its data (int16 as unsigned).

    Any float comes back (NaN and infinities included): a count goes through :func:`_count`.
    """
    p = layout.param(group, name)
    if p is None or p.type == -1 or not p.data:
        return None
    value = float(p.numbers(layout.processor)[0])
    if p.type == 2 and value < 0:
        value += 65536  # counts above 32767 written into the signed 16-bit word
    return value, p.offset


#: Most 3-D points read: the largest count the header's 16-bit word (and an int16
#: ``POINT:USED``) can hold. Real files hold a few hundred at most; a real-typed
#: ``POINT:USED`` may say more and is refused.
MAX_MARKERS = 65535


def _count(layout: Layout, group: str, name: str, low: int, high: int) -> tuple[int, int] | None:
    """A count parameter as an int in ``[low, high]`` and its offset, or None when absent.

    C3D lets any parameter be stored as a real (type 4), so a count can arrive as NaN, an
    infinity, a negative or a fraction: each is refused naming the parameter and its offset.
    """
    got = _first(layout, group, name)
    if got is None:
        return None
    value, offset = got
    if not (math.isfinite(value) and value == int(value) and low <= value <= high):
        raise C3DLayoutError(f"{group}:{name} is {value:g}, expected a whole number from {low} to {high}", offset)
    return int(value), offset


def _motion(layout: Layout, data: bytes, path: str, length_unit, allow_truncated: bool) -> Motion:
    from keyposes.units import resolve_length_unit

    for offset, note in layout.notes:
        _warn(path, offset, note)
    head = layout.header
    proc = layout.processor

    used = _count(layout, "POINT", "USED", 0, MAX_MARKERS)
    n_points = used[0] if used is not None else head["n_points"]
    if n_points <= 0:
        if used is not None:
            raise C3DLayoutError("the file holds no 3-D points (POINT:USED is 0)", used[1])
        raise C3DLayoutError("the file holds no 3-D points (the header's point count is 0, no POINT:USED)", 2)

    scale_p = _first(layout, "POINT", "SCALE")
    scale, scale_at = scale_p if scale_p is not None else (layout.header_scale, 12)
    if not math.isfinite(scale) or scale == 0:
        raise C3DLayoutError(f"POINT:SCALE is {scale}, expected a finite non-zero scale factor", scale_at)

    rate_p = _first(layout, "POINT", "RATE")
    rate, rate_at = rate_p if rate_p is not None and rate_p[0] != 0 else (layout.header_rate, 20)
    if not (math.isfinite(rate) and rate > 0):
        raise C3DLayoutError(f"the point rate is {rate}, expected a positive frame rate in Hz", rate_at)
    if (problem := frame_time_problem(1.0 / rate)) is not None:
        raise C3DLayoutError(f"the point rate is {rate:g} Hz: {problem}", rate_at)

    # Analog samples share each frame; they are skipped, but their count sets the frame size.
    # The parameters (ANALOG:USED channels at ANALOG:RATE) win over the header's word, as in ezc3d.
    analog_words = head["n_analog_words"]
    a_used, a_rate = _count(layout, "ANALOG", "USED", 0, 65535), _first(layout, "ANALOG", "RATE")
    if a_used is not None and a_rate is not None and math.isfinite(a_rate[0]) and a_rate[0] >= 0:
        per_frame = a_rate[0] / rate  # analog samples per point frame
        if not per_frame <= 65535:
            raise C3DLayoutError(
                f"ANALOG:RATE is {a_rate[0]:g} Hz against a point rate of {rate:g} Hz: {per_frame:g} analog "
                "samples a frame, expected at most 65535",
                a_rate[1],
            )
        analog_words = a_used[0] * int(per_frame)
    value_bytes = 2 if scale > 0 else 4
    frame_bytes = (4 * n_points + analog_words) * value_bytes

    data_start = head["data_start"]
    if data_start == 0:
        ds = _count(layout, "POINT", "DATA_START", 1, 65535)
        data_start = ds[0] if ds is not None else 0
    data_offset = (data_start - 1) * 512
    if data_start <= 0 or data_offset <= layout.param_offset:
        raise C3DLayoutError(
            f"the frames start at block {data_start}, expected a block after the parameter section "
            f"(block {layout.param_offset // 512 + 1})",
            16,
        )
    if data_offset > layout.size:
        raise C3DLayoutError(f"the frames start at block {data_start}, beyond the end of the file", 16)
    n_frames, source, declared = _frame_count(layout, path, data_offset, frame_bytes, allow_truncated)

    xyz, invalid = decode_points(data, proc, data_offset, n_frames, n_points, frame_bytes // value_bytes, scale)
    missing = invalid | ~np.isfinite(xyz).all(axis=2) | (xyz == 0).all(axis=2)
    xyz = np.where(missing[:, :, None], np.nan, xyz)
    values = xyz.reshape(n_frames, 3 * n_points)

    markers = tuple(_unique_labels(_labels(layout), n_points))
    units_p = layout.param("POINT", "UNITS")
    units_text = units_p.strings()[0].lower() if units_p is not None and units_p.strings() else ""
    if length_unit is not None:
        unit, cm_per_unit = resolve_length_unit(length_unit, path=path)
    else:
        unit, cm_per_unit = _unit(units_text, path, units_p.offset if units_p is not None else 0)
    bad = first_too_long(np.nan_to_num(xyz), cm_per_unit)
    if bad is not None:
        frame, point, axis = bad
        raise C3DLayoutError(
            f"marker {markers[point]} of frame {frame + 1} is at {xyz[bad]:g} {unit}, more than {MAX_LENGTH_CM:g} cm "
            "from the origin, beyond any capture volume",
            data_offset + frame * frame_bytes + (4 * point + axis) * value_bytes,
        )

    n_missing = missing.sum(axis=0)
    never = [m for m, k in zip(markers, n_missing, strict=True) if k == n_frames]
    if never:
        shown = ", ".join(never[:10]) + (f" and {len(never) - 10} more" if len(never) > 10 else "")
        _warn(
            path,
            data_offset,
            f"{len(never)} of {n_points} markers never seen in any frame, left out of every error: {shown}",
        )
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
            "gaps": {m: int(k) for m, k in zip(markers, n_missing, strict=True)},
            "longest_gap": {m: _longest_run(missing[:, i]) for i, m in enumerate(markers)},
            "missing_total": int(n_missing.sum()),
            "first_frame": head["first_frame"],
            "processor": PROCESSORS[proc],
            "storage": "float32" if scale < 0 else "scaled int16",
            "units_param": units_text or None,
            "rate_hz": rate,
            "frames_declared": declared,
            "frames_source": source,
        },
    )


def _frame_count(
    layout: Layout, path: str, data_offset: int, frame_bytes: int, allow_truncated: bool
) -> tuple[int, str, dict[str, int]]:
    """Reconcile ``POINT:FRAMES``, the header and the file length (see the module docstring)."""
    head = layout.header
    declared: dict[str, int] = {}
    # POINT:LONG_FRAMES is a real in the files that have it (counts past 65535), and some
    # writers store POINT:FRAMES as a real too; 0 in either means "not given" and leaves the
    # count to the header.
    frames_p = _count(layout, "POINT", "FRAMES", 0, 2**31 - 1)
    long_p = _count(layout, "POINT", "LONG_FRAMES", 0, 2**31 - 1)
    for name, p in (("POINT:LONG_FRAMES", long_p), ("POINT:FRAMES", frames_p)):
        if p is not None and p[0] >= 1:
            declared[name] = p[0]
    if head["last_frame"] >= head["first_frame"]:
        declared["header"] = head["last_frame"] - head["first_frame"] + 1
    if not declared:
        raise C3DLayoutError(
            f"no frame count: the header's frames {head['first_frame']}-{head['last_frame']} and no POINT:FRAMES", 6
        )
    available = layout.size - data_offset
    whole = available // frame_bytes
    for source, n in declared.items():
        if 0 < n <= whole:
            return n, source, declared
    most = max(declared.values())
    says = " and ".join(f"{k} ({v})" for k, v in declared.items())
    if whole > 0 and (available % frame_bytes == 0 or allow_truncated):
        _warn(
            path,
            layout.size,
            f"{says} declare more frames than the file holds; it ends after frame {whole} "
            f"({'on a frame boundary' if available % frame_bytes == 0 else 'inside the next'}): read {whole} frames",
            C3DFrameCountWarning,
        )
        return whole, "file length", declared
    raise C3DLayoutError(
        f"the file ends here, inside frame {whole + 1} of the {most} that {says} declare "
        f"(frames start at byte offset {data_offset}, {frame_bytes} bytes each): cut off",
        layout.size,
    )


def _labels(layout: Layout) -> list[str]:
    # Files with more than 255 markers continue the labels in LABELS2, LABELS3, ...
    labels: list[str] = []
    p = layout.param("POINT", "LABELS")
    k = 2
    while p is not None:
        labels += p.strings()
        p = layout.param("POINT", f"LABELS{k}")
        k += 1
    return labels


def _unit(text: str, path: str, offset: int) -> tuple[str, float]:
    from keyposes.units import UNITS

    if not text:
        return "mm", UNITS["mm"]  # POINT:UNITS absent: millimetres is what capture systems write
    for unit, names in _UNIT_NAMES.items():
        if text in names:
            return unit, UNITS[unit]
    starts = {unit for unit, names in _UNIT_NAMES.items() for n in names if len(text) >= 3 and n.startswith(text)}
    if len(starts) == 1:
        unit = starts.pop()
        _warn(path, offset, f"POINT:UNITS is {text!r}, read as a truncated {_UNIT_NAMES[unit][2]!r} ({unit})")
        return unit, UNITS[unit]
    _warn(
        path,
        offset,
        f"POINT:UNITS is {text!r}, not a length unit keyposes knows: centimetres per unit set to 1 "
        "(give length_unit=, or --length-unit, to set it)",
    )
    return "unknown", 1.0


def _unique_labels(labels: list[str], n_markers: int) -> list[str]:
    """One unique name per marker: a repeat of ``A`` becomes ``A_2``, ``A_3``, ...

    The next suffix to try is kept per label, so n repeats cost O(n), not O(n^2).
    """
    names: list[str] = []
    seen: set[str] = set()
    next_suffix: dict[str, int] = {}
    for i in range(n_markers):
        base = labels[i].strip() if i < len(labels) else ""
        name = base or f"M{i + 1:03d}"
        # Repeated labels would make "Marker.X" column names ambiguous.
        if name in seen:
            stem = base or "M"
            k = next_suffix.get(stem, 2)
            while f"{stem}_{k}" in seen:
                k += 1
            name = f"{stem}_{k}"
            next_suffix[stem] = k + 1
        seen.add(name)
        names.append(name)
    return names


def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    padded = np.concatenate([[0], mask.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return int((edges[1::2] - edges[0::2]).max())
