"""What every reader refuses because it cannot be measured: lengths and frame times past documented limits.

A file can hold finite numbers whose derived values are not: a frame time of 1e-320 s is
an infinite frame rate, one of 1e308 s makes the clip's duration infinite, and a position
of 1e308 m is infinitely many centimetres. Forward kinematics sums offsets and position
channels, the error measures square their differences, and the curves turn seconds into
frames, so each would overflow (or divide by zero) far from the file and print numpy
warnings, or break the JSON records. The readers refuse such files at the line (or byte
offset) instead, with limits far past any capture:

- lengths: at most :data:`MAX_LENGTH_CM` (1e10 cm, 100,000 km) in magnitude once in
  centimetres; capture volumes are tens of metres, and even a file in millimetres read as
  metres stays below 1e9 cm;
- frame time: from :data:`MIN_FRAME_TIME` (1 microsecond: 1 MHz, a hundred times the
  fastest optical systems) to :data:`MAX_FRAME_TIME` (one hour a frame);
- angles kept as the file writes them (BVH rotation channels): at most
  :data:`MAX_ANGLE_DEG` (1e100 degrees) in magnitude. No capture turns that far; the bound is
  numerical: unwrapping takes differences of angles (which overflow near 1e308) and the
  embeddings square and sum them, which stays far inside float64 below 1e100.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MAX_ANGLE_DEG",
    "MAX_FRAME_TIME",
    "MAX_LENGTH_CM",
    "MIN_FRAME_TIME",
    "first_past",
    "first_too_long",
    "frame_time_problem",
]

MAX_LENGTH_CM = 1e10
MAX_ANGLE_DEG = 1e100
MIN_FRAME_TIME = 1e-6
MAX_FRAME_TIME = 3600.0


def frame_time_problem(frame_time: float, n_frames: int = 0) -> str | None:
    """Why ``frame_time`` (seconds) cannot be used, or None.

    ``n_frames`` is only used in the message (the duration it would give).
    """
    if MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        return None
    rate = (
        "an infinite frame rate"
        if frame_time == 0 or not np.isfinite(1.0 / frame_time)
        else (f"{1.0 / frame_time:.6g} frames a second")
    )
    return (
        f"the frame time {frame_time:g} s ({rate}) is outside {MIN_FRAME_TIME:g} .. "
        f"{MAX_FRAME_TIME:g} s, the range keyposes measures clips in"
    )


def first_past(values, limit: float) -> tuple[int, ...] | None:
    """Index of the first value of magnitude above ``limit``, or None.

    Parameters
    ----------
    values : array_like of float, any shape
    limit : float

    Returns
    -------
    tuple of int or None
        The index (as :func:`numpy.unravel_index` gives it, row-major order first).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return None
    bad = np.abs(v) > limit
    if not bad.any():
        return None
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), v.shape))


def first_too_long(values, cm_per_unit: float) -> tuple[int, ...] | None:
    """Index of the first length (file units) past :data:`MAX_LENGTH_CM` in centimetres, or None.

    Compared in file units (``MAX_LENGTH_CM / cm_per_unit``): multiplying first could itself
    overflow.
    """
    return first_past(values, MAX_LENGTH_CM / cm_per_unit)
