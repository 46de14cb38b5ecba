"""Writing BVH: every value as :func:`repr` writes it, so a clip read by
:func:`keyposes.io.bvh.read_bvh` and written back round-trips bit for bit; atomically, never
over the clip's own source."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from keyposes.io._atomic import atomic_write_text
from keyposes.motion import Motion, Skeleton

__all__ = ["format_bvh", "write_bvh"]


def _fmt(x: float) -> str:
    # repr is the shortest string that reads back as the same float64; "21.0" -> "21"
    # keeps whole numbers as short as the converters wrote them.
    s = repr(x)
    return s[:-2] if s.endswith(".0") else s


def _format_rows(values: np.ndarray) -> str:
    """Motion lines for ``values`` of shape (n_frames, n_channels), newline-terminated."""
    if values.shape[0] == 0:
        return ""
    # float.__repr__ over tolist() is the fastest exact round-trip formatter available
    # (np.format_float_positional is per element in Python; '%.17g' is longer and slower).
    text = "\n".join(" ".join(map(repr, row)) for row in values.tolist()) + "\n"
    return text.replace(".0 ", " ").replace(".0\n", "\n")


def format_bvh(motion: Motion) -> str:
    """The BVH text of ``motion`` (see :func:`write_bvh`); a Z-up clip (AMASS) is turned to
    BVH's y up first (:func:`keyposes.axes.y_up_motion`)."""
    sk = motion.skeleton
    if sk is None:
        raise ValueError(
            f"{motion.source or 'this motion'} has no skeleton ({motion.format} marker data) "
            "and cannot be written as BVH"
        )
    if motion.up_axis != "y":
        from keyposes.axes import y_up_motion  # imported here: axes imports the kinematics, which import io

        motion = y_up_motion(motion)
        sk = motion.skeleton
        assert sk is not None
    values = np.asarray(motion.values, dtype=np.float64)
    if not np.isfinite(values).all():
        bad = np.argwhere(~np.isfinite(values))[0]
        raise ValueError(f"value at frame {bad[0]}, column {bad[1]} is not finite; BVH cannot hold it")
    if not (motion.frame_time > 0 and math.isfinite(motion.frame_time)):
        raise ValueError(f"frame time must be positive and finite, got {motion.frame_time!r}")
    children: list[list[int]] = [[] for _ in range(sk.n_joints)]
    for j, p in enumerate(sk.parents.tolist()):
        if p >= 0:
            children[p].append(j)
    sites: list[list[np.ndarray]] = [[] for _ in range(sk.n_joints)]
    for p, off in sk.end_sites:
        sites[p].append(np.asarray(off, dtype=np.float64))

    out = ["HIERARCHY"]

    def offset(v) -> str:
        return "OFFSET " + " ".join(_fmt(float(x)) for x in v)

    # Iterative, like the reader, so any skeleton the readers return can be written.
    stack: list[tuple[int, int, bool]] = [(j, 0, False) for j in range(sk.n_joints) if sk.parents[j] < 0][::-1]
    while stack:
        j, depth, closing = stack.pop()
        pad = "\t" * depth
        if closing:
            for off in sites[j]:
                out.extend([pad + "\tEnd Site", pad + "\t{", pad + "\t\t" + offset(off), pad + "\t}"])
            out.append(pad + "}")
            continue
        out.append(f"{pad}{'ROOT' if sk.parents[j] < 0 else 'JOINT'} {sk.names[j]}")
        out.append(pad + "{")
        out.append(pad + "\t" + offset(sk.offsets[j]))
        if sk.channels[j]:
            out.append(f"{pad}\tCHANNELS {len(sk.channels[j])} {' '.join(sk.channels[j])}")
        else:
            out.append(f"{pad}\tCHANNELS 0")
        stack.append((j, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[j]))

    out.append("MOTION")
    out.append(f"Frames: {values.shape[0]}")
    out.append(f"Frame Time: {_fmt(float(motion.frame_time))}")
    # The writer emits joints depth-first; if the skeleton's joint order is not
    # depth-first (possible for skeletons built by hand), reorder the columns to match.
    order = _depth_first(sk, children)
    if order != list(range(sk.n_joints)):
        starts = sk.channel_offsets()
        cols = np.concatenate([np.arange(starts[j], starts[j + 1]) for j in order]).astype(np.int64)
        values = values[:, cols]
    return "\n".join(out) + "\n" + _format_rows(values)


def _depth_first(sk: Skeleton, children: list[list[int]]) -> list[int]:
    order: list[int] = []
    stack = [j for j in range(sk.n_joints) if sk.parents[j] < 0][::-1]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    return order


def write_bvh(motion: Motion, path) -> Path:
    """Write ``motion`` as a BVH file, atomically.

    Parameters
    ----------
    motion : Motion
        A clip with a skeleton; ``values`` of shape (n_frames, n_channels) in degrees
        and file length units, all finite.
    path : str or path-like
        Target file. It is written to a temporary file in the same directory, flushed to
        disk and moved into place, so a failure never leaves a half-written target.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    FormatError
        If ``path`` is (or resolves to) ``motion.source``: the input is never replaced.
    ValueError
        If the motion has no skeleton or holds non-finite values.

    Notes
    -----
    Indentation is one tab per level; joints, channels (in the same order) and End Sites
    are as in the skeleton. Each value is printed as the shortest decimal that reads back
    as the same float64 (``repr``, with a trailing ``.0`` dropped), so
    ``read_bvh(write_bvh(read_bvh(f)))`` gives back every value exactly.
    """
    text = format_bvh(motion)
    return atomic_write_text(path, text, protect=[motion.source] if motion.source else [])
