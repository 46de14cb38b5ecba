"""Detecting what a BVH file leaves unsaid: the synthetic reference pose that converters put
before the capture, and whether position channels on non-root joints replace or add to the
OFFSETs."""

from __future__ import annotations

import numpy as np

from keyposes.motion import POSITION_CHANNELS, Skeleton

__all__ = [
    "detect_reference_frame",
    "position_channel_reading",
    "OUTLIER_RATIO",
    "WHOLE_TOLERANCE",
    "TYPICAL_WINDOW",
    "READING_SAMPLE",
]

#: How many typical frame-to-frame steps the step from frame 0 to frame 1 must exceed.
#: Captured frames differ from their neighbours by about one typical step (1 to 2 times the
#: median on the shared files); the converters' poses differ by 28 to 75 times.
#: 5 sits between with a wide margin on both sides.
OUTLIER_RATIO = 5.0

#: How many steps after the first give the typical step (2 s at 120 fps).
TYPICAL_WINDOW = 240

#: Degrees within which a value counts as a whole number. Files print 4 to 6 decimals, so
#: a captured angle lands this close to a whole number by chance about once in 10^4 per
#: value, once in 10^12 for the three angles of the root.
WHOLE_TOLERANCE = 1e-6

#: At most this many frames, evenly spaced, are measured to decide how position channels on
#: non-root joints are meant (:func:`position_channel_reading`); the bone lengths are the same
#: in every frame of either kind of file, so a sample decides as well as every frame.
READING_SAMPLE = 256


def detect_reference_frame(values, skeleton) -> int | None:
    """Index of a synthetic reference pose at the start of a clip, or ``None``.

    The CMU converters (cgspeed's MotionBuilder- and Daz-friendly BVH) write a pose of
    their own before the captured frames: the MotionBuilder-friendly files a T-pose with
    every rotation a small whole number (``-21 0 0``), the Daz-friendly file one whose
    root rotation is ``0 0 0`` while the root translation and the legs are elsewhere.
    Frame 0 is taken to be such a pose when both hold:

    1. **It looks made, not measured**: the rotation values of the root (the first joint
       that has rotation channels) in frame 0 are all whole numbers, within
       :data:`WHOLE_TOLERANCE` degrees. A converter writes a canonical orientation; a
       captured one is practically never whole on all three axes. Only the root is
       required because the Daz-friendly converter resets only the root (its finger
       joints keep their constant, non-whole bends).
    2. **It does not belong to the motion**: the step from frame 0 to frame 1 is more
       than :data:`OUTLIER_RATIO` times the typical step, where a step is the mean
       absolute change of the rotation channels between consecutive frames (degrees,
       differences wrapped to [-180, 180)) and the typical step is the median of the
       next :data:`TYPICAL_WINDOW` steps. A clip that truly starts in a rest pose moves out of it smoothly,
       so its first step is ordinary and it is not flagged.

    Only frame 0 is considered: that is where converters put the pose.

    Parameters
    ----------
    values : ndarray of shape (n_frames, n_channels)
        Channel values as in the file (degrees for rotation channels).
    skeleton : Skeleton or None
        Gives the rotation columns. ``None`` (marker data) gives ``None``.

    Returns
    -------
    int or None
        ``0`` if frame 0 is a reference pose, else ``None``. Also ``None`` for clips of
        fewer than 3 frames (no typical step to compare with).
    """
    if skeleton is None:
        return None
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or values.shape[0] < 3:
        return None
    rot = np.asarray(skeleton.rotation_columns(), dtype=bool)
    if not rot.any():
        return None
    starts = skeleton.channel_offsets()
    root_cols = None
    for j in range(skeleton.n_joints):
        cols = np.arange(starts[j], starts[j + 1])[rot[starts[j] : starts[j + 1]]]
        if cols.size:
            root_cols = cols
            break
    first = values[0, root_cols]
    if not np.all(np.abs(first - np.round(first)) <= WHOLE_TOLERANCE):
        return None
    # The first TYPICAL_WINDOW steps are enough for a robust median and keep the cost
    # independent of the clip's length.
    # Values near the float64 limit overflow in the differences; such a clip has no
    # measurable step (checked below), so the overflow is not worth a warning.
    with np.errstate(over="ignore", invalid="ignore"):
        diff = np.abs(np.diff(values[: TYPICAL_WINDOW + 2][:, rot], axis=0))
        wrapped = diff > 180.0
        if wrapped.any():
            # Floating-point remainder is slow, so only the few steps that cross +-180 get it.
            diff[wrapped] = np.abs((diff[wrapped] + 180.0) % 360.0 - 180.0)
        steps = diff.mean(axis=1)
    if not np.isfinite(steps).all():
        return None
    typical = float(np.median(steps[1:]))
    first_step = float(steps[0])
    # A still clip has a typical step of 0; a reference pose must still differ from it.
    if first_step > OUTLIER_RATIO * typical and first_step > WHOLE_TOLERANCE:
        return 0
    return None


def position_channel_reading(skeleton: Skeleton, values) -> dict | None:
    """How the position channels of non-root joints are meant, from the bone lengths.

    BVH leaves it open. Exporters that put 6 channels on every joint (Bandai Namco,
    Brekel, LAFAN1) write the joint's whole translation, repeating its OFFSET, so the channels
    *replace* the offset; MakeHuman writes values near 0 that *add to* the offset (its poses
    collapse to a heap when they replace it). The file says which: the OFFSETs give the
    bone lengths, and under the intended reading the bones keep those lengths, while under
    the other they shrink to nearly nothing (MakeHuman read as absolute) or double (Bandai
    read as additive). So both readings are measured on up to 256 evenly spaced frames, and
    the one whose bone lengths stay closer to the OFFSETs' wins; a tie (all offsets zero,
    where both readings agree) keeps the BVH convention, absolute.

    Parameters
    ----------
    skeleton : Skeleton
    values : ndarray of shape (n_frames, n_channels)
        File values (file length units).

    Returns
    -------
    dict or None
        ``None`` when no non-root joint has position channels (nothing to decide) or no
        frame. Else ``{"reading": "absolute" | "additive", "joints": n, "bone_length_error":
        {"absolute": e_a, "additive": e_b}, "additive": tuple of bool per joint}``, where the
        errors are the mean absolute change of those joints' bone lengths relative to the mean
        OFFSET length (0 = lengths kept exactly; ``None`` where hostile values overflow), and ``additive`` is what
        :class:`~keyposes.motion.Skeleton` takes as ``additive_positions``.
    """
    values = np.asarray(values, dtype=np.float64)
    starts = skeleton.channel_offsets()
    joints = [
        j
        for j in range(skeleton.n_joints)
        if skeleton.parents[j] >= 0 and any(c in POSITION_CHANNELS for c in skeleton.channels[j])
    ]
    if not joints or values.shape[0] == 0:
        return None
    rows = values[np.unique(np.linspace(0, values.shape[0] - 1, min(values.shape[0], READING_SAMPLE)).astype(int))]
    offsets = skeleton.offsets[joints]  # (n, 3)
    # Hostile values near the float64 limit overflow here; inf and nan errors compare as
    # "not better", so the decision falls back to the BVH convention without a warning.
    with np.errstate(all="ignore"):
        absolute = np.broadcast_to(offsets, (rows.shape[0],) + offsets.shape).copy()
        additive = absolute.copy()
        for k, j in enumerate(joints):
            for i, c in enumerate(skeleton.channels[j]):
                if c in POSITION_CHANNELS:
                    axis = POSITION_CHANNELS.index(c)
                    absolute[:, k, axis] = rows[:, starts[j] + i]
                    additive[:, k, axis] += rows[:, starts[j] + i]
        rest = np.linalg.norm(offsets, axis=1)
        scale = float(rest.mean())
        errors = {
            name: float(np.abs(np.linalg.norm(t, axis=2) - rest).mean() / scale) if scale > 0 else 0.0
            for name, t in (("absolute", absolute), ("additive", additive))
        }
    is_additive = errors["additive"] < errors["absolute"]
    # meta is printed as JSON, which has no nan or inf
    json_errors = {k: (v if np.isfinite(v) else None) for k, v in errors.items()}
    flags = [False] * skeleton.n_joints
    if is_additive:
        for j in joints:
            flags[j] = True
    return {
        "reading": "additive" if is_additive else "absolute",
        "joints": len(joints),
        "bone_length_error": json_errors,
        "additive": tuple(flags),
    }
