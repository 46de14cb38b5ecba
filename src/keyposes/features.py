"""From a :class:`~keyposes.motion.Motion` to the per-frame arrays of a :class:`~keyposes.clip.Clip`."""

from __future__ import annotations

import numpy as np

from keyposes.clip import Clip
from keyposes.errors import FormatError
from keyposes.kinematics import positions_and_quaternions
from keyposes.motion import ROTATION_CHANNELS, Motion
from keyposes.rotations import euler_filter, make_continuous, unwrap_degrees

__all__ = ["fill_gaps", "frames_used", "make_clip", "unwrapped_channels"]


def unwrapped_channels(motion: Motion, *, euler_filter_angles: bool = True) -> np.ndarray:
    """The file's channels with rotation columns made continuous over time.

    Parameters
    ----------
    motion : Motion
    euler_filter_angles : bool, default True
        Apply :func:`keyposes.rotations.euler_filter` to every joint with three rotation
        channels (as DCCs do after import), so that a frame where the exporter switched to the
        other equivalent Euler triple (``(a + 180, 180 - b, c + 180)``, a gimbal flip) costs
        nothing in channel space. ``False``: only unwrap each column (the behaviour before
        the filter).

    Returns
    -------
    ndarray of shape (n_frames, n_channels)
        Rotation columns in degrees without 360-degree jumps (179 -> -179 becomes 179 -> 181)
        and, with the filter, on the equivalent triple nearest the previous frame; the first
        frame keeps its values; every frame's joint rotations are unchanged. Joints with one or
        two rotation channels are only unwrapped (they have no second triple). Position columns
        as in the file (file units). Marker data is returned as it is.
    """
    if motion.skeleton is None:
        return np.array(motion.values, dtype=np.float64)
    skeleton = motion.skeleton
    # Unwrap every column and put the position columns back: columns are unwrapped each on
    # its own, so the rotation columns are the same numbers as unwrapping them alone, without
    # gathering and scattering most of the clip through a column mask.
    values = unwrap_degrees(motion.values)
    pos = ~skeleton.rotation_columns()
    if pos.any():
        values[:, pos] = motion.values[:, pos]
    if euler_filter_angles:
        starts = skeleton.channel_offsets()
        triples = [
            [starts[j] + i for i, c in enumerate(skeleton.channels[j]) if c in ROTATION_CHANNELS]
            for j in range(skeleton.n_joints)
        ]
        cols = np.array([t for t in triples if len(t) == 3], dtype=np.int64).reshape(-1, 3)
        if cols.size:
            values[:, cols] = euler_filter(values[:, cols])
    return values


def frames_used(motion: Motion, *, keep_reference_frame: bool = False, start=None, stop=None) -> tuple[int, int]:
    """The file frame range ``[first, stop)`` a clip is made of.

    The detected reference frame is left out when it is the first frame (unless
    ``keep_reference_frame``); ``start`` and ``stop`` (file indices, Python slice semantics
    with negatives counted from the end) narrow the range further.

    Raises
    ------
    ValueError
        If the range is empty.
    """
    n = motion.n_frames
    first = 1 if (motion.reference_frame == 0 and not keep_reference_frame) else 0
    lo, hi, _ = slice(start, stop).indices(n)
    lo = max(lo, first)
    if hi <= lo:
        raise ValueError(
            f"no frames to use: the clip has {n} frame(s)"
            + (" and the first is the reference pose, left out (keep it with --keep-reference-frame)" if first else "")
            if start is None and stop is None
            else f"no frames to use: frames {lo} to {hi - 1} of {n}"
        )
    return lo, hi


def fill_gaps(x) -> np.ndarray:
    """Fill NaN gaps by linear interpolation over time, holding the first and last samples.

    Parameters
    ----------
    x : array_like of shape (n_frames, n_columns)

    Returns
    -------
    ndarray of the same shape
        A column with no finite sample at all stays NaN.
    """
    x = np.array(x, dtype=np.float64)
    t = np.arange(x.shape[0])
    for c in range(x.shape[1]):
        ok = np.isfinite(x[:, c])
        if ok.all() or not ok.any():
            continue
        # np.interp holds the end values outside the known samples, as wanted at the edges
        x[~ok, c] = np.interp(t[~ok], t[ok], x[ok, c])
    return x


def make_clip(motion: Motion, *, keep_reference_frame: bool = False, start=None, stop=None) -> Clip:
    """The arrays every embedding, selector and error measure works on.

    Parameters
    ----------
    motion : Motion
    keep_reference_frame : bool, default False
        Keep a detected reference frame (T-pose) that is the first frame.
    start, stop : int, optional
        File frame indices narrowing the frames used to ``start .. stop - 1``.

    Returns
    -------
    Clip
        ``channels``: :func:`unwrapped_channels` of the frames used (unwrapped on those frames
        only, so a dropped reference frame does not shift the unwrapping); ``positions``: world
        joint positions in cm; ``quaternions``: local joint rotations made sign-continuous;
        ``start``: file index of the first frame used. For marker data, ``channels`` are the
        marker coordinates (file units) and ``positions`` the markers in cm, both gap-filled
        by linear interpolation over time (ends held), and ``quaternions`` is ``None``; a
        marker with no sample in the frames used is left out of every array and named in
        ``unseen``.

    Examples
    --------
    >>> import keyposes as kp
    >>> clip = kp.make_clip(kp.read(kp.sample_path()))  # the T-pose first frame left out
    >>> clip.start, clip.n_frames, clip.positions.shape
    (1, 343, (343, 31, 3))
    """
    lo, hi = frames_used(motion, keep_reference_frame=keep_reference_frame, start=start, stop=stop)
    sub = motion.frames(lo, hi)
    unseen: tuple[str, ...] = ()
    if motion.skeleton is None:
        all_names = (
            tuple(motion.markers)
            if motion.markers is not None
            else tuple(f"marker{i}" for i in range(sub.values.shape[1] // 3))
        )
        # A marker with no sample in the frames used cannot be measured: it is left out (the
        # errors are over the markers seen) and named in Clip.unseen and the record.
        seen = np.isfinite(sub.values.reshape(sub.n_frames, -1, 3)).all(axis=2).any(axis=0)
        if not seen.any():
            raise FormatError(
                f"no marker has a sample in frames {lo} to {hi - 1}: nothing to measure", path=motion.source
            )
        unseen = tuple(n for n, s in zip(all_names, seen, strict=True) if not s)
        names = tuple(n for n, s in zip(all_names, seen, strict=True) if s)
        channels = fill_gaps(sub.values[:, np.repeat(seen, 3)])
        rotation_columns = np.zeros(channels.shape[1], dtype=bool)
        positions = channels.reshape(channels.shape[0], -1, 3) * motion.cm_per_unit
        quaternions = None
    else:
        channels = unwrapped_channels(sub)
        rotation_columns = motion.skeleton.rotation_columns()
        # one pass over the frames for both (the rotations are needed for the positions)
        positions, quaternions = positions_and_quaternions(sub, scale=motion.cm_per_unit)
        quaternions = make_continuous(quaternions)
        names = tuple(motion.skeleton.names)
    return Clip(
        channels=channels,
        rotation_columns=rotation_columns,
        positions=positions,
        quaternions=quaternions,
        joint_names=names,
        fps=motion.fps,
        start=lo,
        skeleton=motion.skeleton,
        cm_per_unit=float(motion.cm_per_unit),
        positions_known=bool(motion.positions_known),
        up_axis=motion.up_axis,
        unseen=unseen,
    )
