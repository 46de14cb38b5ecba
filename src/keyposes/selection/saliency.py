"""Key frames at the peaks of multiscale curve saliency (Bulut & Capin 2007; Halit & Capin 2011).

Mesh saliency (Lee, Varshney & Jacobs 2005) carried over to joint trajectories: the
curvature of each joint's position curve, a centre-surround difference of Gaussian-weighted
averages at five scales, each scale normalised and suppressed where it has many similar
peaks, summed over scales and joints. Keys are the strongest peaks of the frame saliency.
"""

from __future__ import annotations

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.options import Option
from keyposes.selection._common import fill_longest_gaps
from keyposes.selection._protocol import Inputs, Selector

__all__ = ["SELECTOR", "curvature", "frame_saliency", "saliency_keys"]


def curvature(c, *, fps: float, min_speed: float = 5.0) -> np.ndarray:
    """Curvature ``|c' x c''| / |c'|^3`` of trajectories over time, 1/cm.

    Parameters
    ----------
    c : ndarray of shape (n_frames, n_curves, 3)
        Positions, cm.
    fps : float
        Frames per second (derivatives are per second).
    min_speed : float
        Speeds below this (cm/s) count as this in the denominator: a joint at rest has an
        undefined direction and its curvature is otherwise capture noise over ~zero.

    Returns
    -------
    kappa : ndarray of shape (n_frames, n_curves)
    """
    c = np.asarray(c, dtype=np.float64)
    v = np.gradient(c, axis=0) * fps
    a = np.gradient(v, axis=0) * fps
    speed = np.maximum(np.linalg.norm(v, axis=-1), min_speed)
    return np.linalg.norm(np.cross(v, a), axis=-1) / speed**3


def _gaussian_average(kappa, s):
    """G(kappa, t, s): Gaussian-weighted mean over |u - t| < 2 s, renormalised at the ends."""
    from scipy.ndimage import correlate1d  # on use: scipy.ndimage costs 0.5 s to import

    r = int(np.ceil(2.0 * s)) - 1  # the largest whole offset strictly below 2 s
    u = np.arange(-r, r + 1)
    w = np.exp(-(u**2) / (2.0 * s * s))
    num = correlate1d(kappa, w, axis=0, mode="constant", cval=0.0)
    den = correlate1d(np.ones_like(kappa), w, axis=0, mode="constant", cval=0.0)
    return num / den


def _suppress(S):
    """Normalise each column to [0, 1] and multiply by (1 - m)^2, m the mean local maximum
    other than the global one (Itti's operator, as mesh saliency uses it)."""
    from scipy.signal import find_peaks  # on use: scipy.signal costs a second to import

    out = np.zeros_like(S)
    for c in range(S.shape[1]):
        col = S[:, c]
        top = col.max()
        if not top > 0:
            continue
        col = col / top
        peaks, _ = find_peaks(col)
        others = col[peaks][col[peaks] < 1.0]
        m = others.mean() if others.size else 0.0
        out[:, c] = col * (1.0 - m) ** 2
    return out


def frame_saliency(
    positions, *, fps: float, base_scale: float | None = None, joints=None, min_speed: float = 5.0
) -> np.ndarray:
    """Saliency of each frame, shape (n_frames,), the sum over joints and scales.

    Parameters
    ----------
    positions : ndarray of shape (n_frames, n_joints, 3)
        World joint positions, cm.
    fps : float
    base_scale : float, optional
        ``e`` in frames; the scales are ``s_i = (i + 1) e`` for ``i = 1..5``. Default
        ``fps / 30`` (one frame at 30 fps: scales from 1/15 s to 1/5 s, surrounds to 0.4 s).
    joints : sequence of int, optional
        Which joints' trajectories to use (default all, the root included).
    min_speed : float
        See :func:`curvature`.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if joints is not None:
        joints = np.asarray(joints, dtype=np.int64)
        if joints.ndim != 1 or joints.size == 0 or np.any(joints < 0) or np.any(joints >= positions.shape[1]):
            raise ValueError(f"joints must be indices in 0..{positions.shape[1] - 1}")
        positions = positions[:, joints]
    e = fps / 30.0 if base_scale is None else float(base_scale)
    if not e > 0:
        raise ValueError(f"base_scale must be > 0 frames, got {base_scale!r}")
    kappa = curvature(positions, fps=fps, min_speed=min_speed)
    total = np.zeros(kappa.shape[0])
    for i in range(1, 6):
        s = (i + 1) * e
        S = np.abs(_gaussian_average(kappa, s) - _gaussian_average(kappa, 2.0 * s))
        total += _suppress(S).sum(axis=1)
    return total


def saliency_keys(
    P,
    n_keys: int,
    *,
    fps: float,
    base_scale: float | None = None,
    joints=None,
    min_gap: int | None = None,
    min_speed: float = 5.0,
) -> np.ndarray:
    """Keys at the strongest saliency peaks.

    Peaks of the frame saliency closer than ``min_gap`` frames are fused (the stronger
    stays); the ``n_keys - 2`` strongest interior peaks join the two end frames. When there
    are too few peaks, the longest gaps between keys are halved until the count is met.

    Parameters
    ----------
    P : array_like of shape (n_frames, n_joints, 3)
        Joint (or marker) positions, cm (``clip.positions``).
    n_keys : int
        ``2 <= n_keys <= n_frames``.
    fps : float
        Frames per second.
    base_scale, joints, min_speed
        See :func:`frame_saliency`.
    min_gap : int, optional
        Frames; default ``round(2 e)`` (the smallest scale), at least 1.

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64
    """
    from scipy.signal import find_peaks  # on use: scipy.signal costs a second to import

    n = P.shape[0]
    n_keys = check_n_keys(n_keys, n)
    sal = frame_saliency(P, fps=fps, base_scale=base_scale, joints=joints, min_speed=min_speed)
    e = fps / 30.0 if base_scale is None else float(base_scale)
    gap = max(1, round(2 * e)) if min_gap is None else int(min_gap)
    if gap < 1:
        raise ValueError(f"min_gap must be >= 1 frame, got {min_gap!r}")
    peaks, _ = find_peaks(sal, distance=gap)
    peaks = peaks[(peaks > 0) & (peaks < n - 1)]
    # strongest first; equal saliency goes to the earlier frame
    order = np.lexsort((peaks, -sal[peaks]))
    chosen = peaks[order[: n_keys - 2]]
    keys = fill_longest_gaps([0, n - 1, *chosen.tolist()], n_keys)
    return np.asarray(keys, dtype=np.int64)


def _select(x: Inputs, n_keys: int, /, **options) -> np.ndarray:
    return saliency_keys(x.positions, n_keys, fps=x.fps, **options)


#: The options of the saliency method (checked where it runs: see :func:`frame_saliency`).
OPTIONS = (
    Option(
        "base_scale",
        "float",
        None,
        "the smallest Gaussian scale, e (default: fps / 30)",
        unit="frames",
        low=0,
        closed="neither",
        none=True,
    ),
    Option("joints", "any", None, "the joints whose trajectories count (default: all)"),
    Option(
        "min_gap",
        "int",
        None,
        "peaks closer than this are fused (default: round(2 e))",
        unit="frames",
        low=1,
        none=True,
    ),
    Option("min_speed", "float", 5.0, "below this speed a frame's curvature is 0", unit="cm/s", low=0),
)

SELECTOR = Selector(_select, needs=("positions",), options=OPTIONS, summary="multiscale curve saliency")
