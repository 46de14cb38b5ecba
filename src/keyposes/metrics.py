"""Error measures of a rebuilt clip.

Two places to measure, as the Animation Compression Library does: in the file's channels
(the paper's mean absolute error, section 4.2) and where a viewer sees it, in joint
positions in centimetres (mean, 99th percentile and largest, with the worst frame and joint).
Frame indices returned here are row indices of the arrays given; callers add the clip's
start to name file frames.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MEASURES",
    "POSITION_MEASURES",
    "angle_difference",
    "channel_differences",
    "channel_errors",
    "frame_channel_error",
    "position_distances",
    "position_errors",
]


#: Error measures an error budget (``Budget.max_error``) can limit: the joint position
#: measures in centimetres, then the paper's channel measures (degrees and file units).
#: A new measure goes here and into :func:`position_errors` or :func:`channel_errors`.
POSITION_MEASURES = ("position_max_cm", "position_p99_cm", "position_mean_cm")
MEASURES = (*POSITION_MEASURES, "max_abs", "mae")
#: The entries of :func:`position_errors` (None where a clip's joint positions are not known).
POSITION_ERROR_FIELDS = (*POSITION_MEASURES, "position_max_frame", "position_max_joint")


def angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` in degrees wrapped into [-180, 180): a 359-degree difference is -1."""
    return (np.asarray(a, dtype=np.float64) - b + 180.0) % 360.0 - 180.0


def channel_differences(X: np.ndarray, X_rebuilt: np.ndarray, rotation_columns: np.ndarray) -> np.ndarray:
    """Signed per-value differences ``X_rebuilt - X``, rotation columns compared as angles.

    Parameters
    ----------
    X, X_rebuilt : ndarray of shape (n_frames, n_channels)
        Original and rebuilt channels (degrees for rotations, file units for positions).
    rotation_columns : ndarray of shape (n_channels,), bool
        Which columns hold angles in degrees.

    Returns
    -------
    ndarray of shape (n_frames, n_channels)
    """
    X = np.asarray(X, dtype=np.float64)
    X_rebuilt = np.asarray(X_rebuilt, dtype=np.float64)
    if X.shape != X_rebuilt.shape:
        raise ValueError(f"shapes differ: {X.shape} and {X_rebuilt.shape}")
    rot = np.asarray(rotation_columns, dtype=bool)
    d = np.empty(X.shape)
    for s in _blocks(X.shape[0]):
        d[s] = _differences(X[s], X_rebuilt[s], rot)
    return d


#: Rows per block of the error measures: what each block needs stays in cache, and no
#: temporary grows with the take (see ``docs/scaling.md``); row-wise results do not
#: depend on the block size.
BLOCK_FRAMES = 4096


def _blocks(n_rows: int, block: int | None = None):
    block = BLOCK_FRAMES if block is None else block
    for start in range(0, n_rows, block):
        yield slice(start, min(start + block, n_rows))


def _differences(X, X_rebuilt, rot):
    d = X_rebuilt - X
    if rot.any():
        # the same numbers as angle_difference, written in place on the block
        r = d[:, rot]
        r += 180.0
        np.mod(r, 360.0, out=r)
        r -= 180.0
        d[:, rot] = r
    return d


def channel_errors(
    X: np.ndarray,
    X_rebuilt: np.ndarray,
    rotation_columns: np.ndarray,
    *,
    channel_names: tuple[str, ...] | None = None,
) -> dict:
    """The paper's mean absolute error, plus RMSE and the largest error with its place.

    ``mae`` is the paper's formula: (1 / (n_frames x n_channels)) sum |F(n) - F'(n)| over
    every frame and channel (section 4.2, N = frames x 96 for CMU).

    Returns
    -------
    dict with ``mae``, ``rmse``, ``max_abs`` (file units: degrees and length units mixed, as
    in the paper), ``max_abs_frame`` (row index), ``max_abs_channel`` (name if
    ``channel_names`` is given, else column index).
    """
    d = channel_differences(X, X_rebuilt, rotation_columns)
    if d.size == 0:
        raise ValueError("no values to compare")
    np.abs(d, out=d)  # in place: one array of the clip's size, not three
    frame, column = np.unravel_index(int(np.argmax(d)), d.shape)
    max_abs = float(d[frame, column])
    mae = float(d.mean())
    np.multiply(d, d, out=d)
    return {
        "mae": mae,
        "rmse": float(np.sqrt(np.mean(d))),
        "max_abs": max_abs,
        "max_abs_frame": int(frame),
        "max_abs_channel": channel_names[column] if channel_names is not None else int(column),
    }


def frame_channel_error(X: np.ndarray, X_rebuilt: np.ndarray, rotation_columns: np.ndarray) -> np.ndarray:
    """Mean absolute channel error of each frame, shape (n_frames,)."""
    X = np.asarray(X, dtype=np.float64)
    X_rebuilt = np.asarray(X_rebuilt, dtype=np.float64)
    if X.shape != X_rebuilt.shape:
        raise ValueError(f"shapes differ: {X.shape} and {X_rebuilt.shape}")
    rot = np.asarray(rotation_columns, dtype=bool)
    out = np.empty(X.shape[0])
    for s in _blocks(X.shape[0]):
        out[s] = np.abs(_differences(X[s], X_rebuilt[s], rot)).mean(axis=1)
    return out


def position_distances(P: np.ndarray, P_rebuilt: np.ndarray) -> np.ndarray:
    """Distance between original and rebuilt joint positions, shape (n_frames, n_joints).

    ``P`` and ``P_rebuilt`` have shape (n_frames, n_joints, 3), in centimetres; the result is
    in centimetres too.
    """
    P = np.asarray(P, dtype=np.float64)
    P_rebuilt = np.asarray(P_rebuilt, dtype=np.float64)
    if P.shape != P_rebuilt.shape or P.ndim != 3 or P.shape[-1] != 3:
        raise ValueError(f"expected two (n_frames, n_joints, 3) arrays, got {P.shape} and {P_rebuilt.shape}")
    out = np.empty(P.shape[:2])
    for s in _blocks(P.shape[0]):
        out[s] = np.linalg.norm(P_rebuilt[s] - P[s], axis=-1)
    return out


def position_errors(P: np.ndarray, P_rebuilt: np.ndarray, joint_names: tuple[str, ...] | None = None) -> dict:
    """Joint position error in centimetres, reported as the ACL reports its CMU results.

    Parameters
    ----------
    P, P_rebuilt : ndarray of shape (n_frames, n_joints, 3)
        World joint positions, centimetres.
    joint_names : tuple of str, optional
        Names the worst joint in the result.

    Returns
    -------
    dict with ``position_mean_cm``, ``position_p99_cm`` (99th percentile over every frame
    and joint), ``position_max_cm``, ``position_max_frame`` (row index) and
    ``position_max_joint`` (name, or index without ``joint_names``).
    """
    dist = position_distances(P, P_rebuilt)
    if dist.size == 0:
        raise ValueError("no positions to compare")
    frame, joint = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return {
        "position_mean_cm": float(dist.mean()),
        "position_p99_cm": float(np.percentile(dist, 99)),
        "position_max_cm": float(dist[frame, joint]),
        "position_max_frame": int(frame),
        "position_max_joint": joint_names[joint] if joint_names is not None else int(joint),
    }
