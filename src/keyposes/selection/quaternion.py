"""Key frames by quaternion distance (Shen, Sun & Pan 2004).

The distance of two poses is ``D(a, b) = sum_j w_j 2 arccos |<q_j(a), q_j(b)>|`` (radians)
over the joints' local rotations, plus optionally ``translation_weight * |p(a) - p(b)|`` for
the root position (cm). Walking forward from frame 0, frame ``t`` becomes a key as soon as
``D(t, last key) > delta``; the last frame is always a key. A count is met by bisecting
``delta``; see :func:`quaternion_keys` for what happens where the count jumps past it. The
numba kernels are in :mod:`keyposes.selection._quaternion_kernels`, imported on first use.
"""

from __future__ import annotations

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.errors import SettingsError
from keyposes.options import Option
from keyposes.selection._protocol import Inputs, Selector

__all__ = ["SELECTOR", "frame_distance", "joint_weights", "quaternion_keys", "threshold_keys"]


def _unit(q):
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0) or not np.all(np.isfinite(norm)):
        raise ValueError("quaternions must be finite and non-zero")
    return np.ascontiguousarray(q / norm)


def joint_weights(parents, *, falloff: float = 0.5) -> np.ndarray:
    """Weights that fall off down the hierarchy: ``falloff ** depth`` (root depth 0).

    Parameters
    ----------
    parents : array_like of shape (n_joints,), int
        Parent of each joint, ``-1`` for the root, parents before children.
    """
    parents = np.asarray(parents, dtype=np.int64)
    depth = np.zeros(parents.shape[0])
    for j, p in enumerate(parents):
        depth[j] = 0 if p < 0 else depth[p] + 1
    return falloff**depth


def _weights(weights, n_joints, parents, falloff):
    if weights is None:
        return np.ones(n_joints)
    if isinstance(weights, str):
        if weights != "hierarchy":
            raise ValueError(f"weights must be None, 'hierarchy' or an array, got {weights!r}")
        if parents is None:
            raise ValueError("weights='hierarchy' needs parents= (the skeleton's parent array)")
        w = joint_weights(parents, falloff=falloff)
    else:
        w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n_joints,) or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError(f"weights must be {n_joints} finite non-negative numbers")
    return w


def frame_distance(
    clip, a: int, b: int, *, weights=None, parents=None, falloff: float = 0.5, translation_weight: float = 0.0
) -> float:
    """``D(a, b)`` of two frames of ``clip`` (radians, plus ``translation_weight`` per cm)."""
    from keyposes.selection._quaternion_kernels import _distance

    q = _quaternions(clip)
    w = _weights(weights, q.shape[1], _parents(clip, parents), falloff)
    return float(
        _distance(
            q,
            np.ascontiguousarray(clip.positions[:, 0, :], dtype=np.float64),
            w,
            float(translation_weight),
            int(a),
            int(b),
        )
    )


def _parents(clip, parents):
    """The parent array given, else the clip's skeleton's."""
    if parents is None and getattr(clip, "skeleton", None) is not None:
        return clip.skeleton.parents
    return parents


def _quaternions(clip):
    if clip.quaternions is None:
        raise ValueError(
            "the quaternion selector needs joint rotations; this clip is marker "
            "data (quaternions is None): use another selector"
        )
    return _unit(clip.quaternions)


def threshold_keys(
    clip, delta: float, *, weights=None, parents=None, falloff: float = 0.5, translation_weight: float = 0.0
) -> np.ndarray:
    """The keys of the forward walk with threshold ``delta`` (the original algorithm)."""
    from keyposes.selection._quaternion_kernels import _walk

    q = _quaternions(clip)
    w = _weights(weights, q.shape[1], _parents(clip, parents), falloff)
    p = np.ascontiguousarray(clip.positions[:, 0, :], dtype=np.float64)
    return _walk(q, p, w, float(translation_weight), float(delta))[0]


def quaternion_keys(
    q,
    root,
    n_keys: int,
    *,
    parents=None,
    weights=None,
    falloff: float = 0.5,
    translation_weight: float = 0.0,
    n_iter: int = 64,
) -> np.ndarray:
    """Exactly ``n_keys`` keys by the quaternion-distance walk.

    ``delta`` is bisected between 0 and an upper bound of every distance (where the walk
    keeps only the two ends). The count is not strictly monotone in ``delta`` (a later key
    moves when an earlier one does), so the bisection keeps a threshold ``lo`` with at least
    ``n_keys`` keys and ``hi`` with fewer. When no threshold gives the count exactly, the
    walk at ``lo`` is trimmed: the interior keys with the smallest jump ``D(key, previous
    key)`` (the least change when they were taken) are dropped, ties to the later key.

    Parameters
    ----------
    q : array_like of shape (n_frames, n_joints, 4)
        Unit local joint rotations (w, x, y, z), e.g. ``clip.quaternions`` (marker data has none).
    root : array_like of shape (n_frames, 3)
        The root joint's path, cm (``clip.positions[:, 0, :]``).
    n_keys : int
        ``2 <= n_keys <= clip.n_frames``.
    weights : None, "hierarchy" or array_like of shape (n_joints,)
        Per-joint weights ``w_j``: 1 for every joint by default (the source gives no table);
        ``"hierarchy"`` is ``falloff ** depth`` (the registry entry passes the skeleton's ``parents``).
    parents : array_like of shape (n_joints,), optional
        The skeleton's parent array, for ``"hierarchy"``.
    falloff : float
        Weight ratio from a joint to its children for ``"hierarchy"``.
    translation_weight : float
        Radians per cm of root displacement added to ``D``; 0 by default, as in the
        source's distance, which compares rotations only.
    n_iter : int
        Bisection steps (64 reaches adjacent floating-point thresholds).

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64
    """
    from keyposes.selection._quaternion_kernels import _walk

    n = q.shape[0]
    n_keys = check_n_keys(n_keys, n)
    w = _weights(weights, q.shape[1], parents, falloff)
    tw = float(translation_weight)
    if tw < 0:
        raise ValueError("translation_weight must be >= 0")
    p = np.ascontiguousarray(root, dtype=np.float64)
    lo = -1.0  # D >= 0 > lo: every frame is a key
    span = np.ptp(p, axis=0) if tw else np.zeros(3)
    hi = np.pi * w.sum() + tw * float(np.linalg.norm(span)) + 1.0
    keys_lo, jump_lo = _walk(q, p, w, tw, lo)
    if keys_lo.shape[0] == n_keys:
        return keys_lo
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        keys, jump = _walk(q, p, w, tw, mid)
        if keys.shape[0] == n_keys:
            return keys
        if keys.shape[0] > n_keys:
            lo, keys_lo, jump_lo = mid, keys, jump
        else:
            hi = mid
    # trim the walk at lo (more keys than asked) by the smallest jumps
    interior = np.arange(1, keys_lo.shape[0] - 1)
    order = np.lexsort((-interior, jump_lo[interior]))  # smallest jump first, later first on ties
    drop = interior[order[: keys_lo.shape[0] - n_keys]]
    return np.delete(keys_lo, drop)


def _select(x: Inputs, n_keys: int, /, *, parents=None, **options) -> np.ndarray:
    if x.quaternions is None or x.positions is None:
        raise SettingsError(
            "the quaternion selector needs joint rotations, and marker data has none: use another method"
        )
    if parents is None and x.skeleton is not None:
        parents = x.skeleton.parents
    return quaternion_keys(_unit(x.quaternions), x.positions[:, 0, :], n_keys, parents=parents, **options)


#: The options of the quaternion-distance method (see :func:`quaternion_keys`).
OPTIONS = (
    Option("weights", "any", None, "per-joint weights: 1 each (default), 'hierarchy', or one number per joint"),
    Option("parents", "any", None, "the parent array for 'hierarchy' (default: the skeleton's)"),
    Option("falloff", "float", 0.5, "weight ratio from a joint to its children, for 'hierarchy'"),
    Option(
        "translation_weight",
        "float",
        0.0,
        "radians per cm of root displacement added to the distance",
        unit="rad/cm",
        low=0,
    ),
    Option("n_iter", "int", 64, "bisection steps of the threshold", low=0),
)

SELECTOR = Selector(
    _select, needs=("quaternions", "positions"), options=OPTIONS, summary="quaternion distance (Shen, Sun & Pan 2004)"
)
