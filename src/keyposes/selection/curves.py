"""The paper's key-frame method: characteristic curves of an embedding.

Embed the frames (t-SNE to 3-D by default), treat each embedded coordinate ``y_d(t)`` as a
curve over frame index, smooth it, and take as key frames its turning points (local
extrema), its zero crossings and optionally its inflection points, pooled over the
curves and fused where they fall closer together than a minimum gap. The first and last
frames are always keys. See ``docs/method.md`` for the reading of the paper behind each
choice and the calibration of the defaults.
"""

from __future__ import annotations

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.errors import SettingsError
from keyposes.options import Option
from keyposes.selection._common import fill_longest_gaps
from keyposes.selection._protocol import Inputs, Selector

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_MIN_GAP",
    "DEFAULT_SMOOTHING",
    "KINDS",
    "SELECTOR",
    "candidates",
    "characteristic_curves",
    "select_from_embedding",
]

#: The candidate kinds, all used by default: both readings of the paper's "inflection
#: points" (turning points, as the same lab's patent uses, and strict inflections), plus its
#: crossings of the x-axis.
KINDS = ("extrema", "zero_crossings", "inflections")
#: Standard deviation of the Gaussian that smooths each curve, seconds: 0.025 s passes
#: motion below about 6 Hz (gain 0.7 there), the usual low-pass cut-off for human movement.
DEFAULT_SMOOTHING = 0.025
#: Keys closer than this are fused (the more prominent one is kept), seconds. With the
#: default kinds this sets the key rate: about one key per 0.2 s (see docs/method.md).
DEFAULT_MIN_GAP = 0.15
#: Frame rate assumed when an embedding is given without one (the CMU capture rate).
DEFAULT_FPS = 120.0


def characteristic_curves(Y, *, smoothing: float | None = DEFAULT_SMOOTHING, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Smoothed, centred characteristic curves of an embedding.

    Each coordinate is a curve sampled at every frame, so "interpolating" it (the paper's
    word) only needs to remove the frame-to-frame jitter that t-SNE leaves: the curve is
    convolved with a Gaussian whose width is a time, so the result does not depend on
    the capture rate. Ends are reflected, so the curves keep a zero slope there instead of
    being pulled towards zero.

    Parameters
    ----------
    Y : array_like of shape (n_frames, n_curves) or (n_frames,)
        The embedding, one row per frame.
    smoothing : float or None, default 0.025
        Standard deviation of the Gaussian, seconds. ``None`` or 0: no smoothing.
    fps : float, default 120
        Frames per second of ``Y``.

    Returns
    -------
    ndarray of shape (n_frames, n_curves)
        The curves, each re-centred to mean 0 (so zero crossings are those of the centred
        coordinate).
    """
    Y = _as_curves(Y)
    if fps is None or not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    if smoothing is not None and smoothing < 0:
        raise ValueError(f"smoothing must be >= 0 seconds, got {smoothing!r}")
    if smoothing:
        # imported on use, like scipy.signal below: the CLI imports this module for its
        # option names, and scipy's signal and ndimage cost 1.5 s to import
        from scipy.ndimage import gaussian_filter1d

        Y = gaussian_filter1d(Y, sigma=smoothing * fps, axis=0, mode="reflect")
    return Y - Y.mean(axis=0)


def candidates(
    Y,
    *,
    kinds=KINDS,
    smoothing: float | None = DEFAULT_SMOOTHING,
    min_gap: float = DEFAULT_MIN_GAP,
    fps: float = DEFAULT_FPS,
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate key frames of an embedding and their prominence.

    Candidates of each requested kind are found on every smoothed curve
    (:func:`characteristic_curves`), pooled, and fused: taken in order of decreasing
    prominence, a candidate is kept only if it is at least ``min_gap`` from every frame
    kept so far. The first and last frames are always kept (prominence ``inf``).

    Prominence, a fraction of ``scale`` = the largest range (max - min) among the curves,
    so the curves are compared in the embedding's own units and a small coordinate's
    wiggles do not count as much as a large coordinate's swings:

    - ``"extrema"`` (y' = 0): the topographic prominence of the peak (of y for a maximum,
      of -y for a minimum), :func:`scipy.signal.peak_prominences`: how far the curve must
      descend from it before it can climb higher.
    - ``"zero_crossings"`` (y = 0): the smaller of the peak heights ``max |y|`` of the two
      excursions (lobes) the crossing separates, so a crossing between two big swings is
      prominent and a curve dithering near 0 is not.
    - ``"inflections"`` (y'' changes sign, i.e. extrema of y'): the topographic prominence
      of that extremum of y', as a fraction of the largest range among the curves' y'
      (for a sine, extrema and inflections then weigh alike).

    A zero crossing is placed at the frame of the bracketing pair with the smaller
    ``|y|``; an extremum at the extreme sample (middle of a plateau).

    Parameters
    ----------
    Y : array_like of shape (n_frames, n_curves) or (n_frames,)
        The embedding (raw; it is smoothed here).
    kinds : sequence of {"extrema", "zero_crossings", "inflections"}
        Which candidates to take; default all three.
    smoothing : float or None, default 0.025
        Gaussian standard deviation, seconds (see :func:`characteristic_curves`).
    min_gap : float, default 0.15
        Minimum distance between kept candidates, seconds; converted to
        ``max(1, round(min_gap * fps))`` frames. 0 keeps every distinct frame.
    fps : float, default 120
        Frames per second.

    Returns
    -------
    frames : ndarray of shape (n_candidates,), int64
        Sorted, unique frame indices, including 0 and n_frames - 1.
    prominence : ndarray of shape (n_candidates,), float64
        Prominence of each (``inf`` for the two ends).
    """
    frames, prominence = _pooled(Y, kinds=kinds, smoothing=smoothing, fps=fps)
    n_frames = _as_curves(Y).shape[0]
    keep = _fuse(frames, prominence, n_frames, _gap_frames(min_gap, fps))
    return frames[keep], prominence[keep]


def select_from_embedding(
    Y,
    *,
    n_keys: int | None = None,
    kinds=KINDS,
    min_gap: float = DEFAULT_MIN_GAP,
    smoothing: float | None = DEFAULT_SMOOTHING,
    fps: float = DEFAULT_FPS,
) -> np.ndarray:
    """Key frames from an embedding by the characteristic-curve method.

    Parameters
    ----------
    Y : array_like of shape (n_frames, n_curves) or (n_frames,)
        The embedding, one row per frame.
    n_keys : int or None, default None
        ``None``: every fused candidate (:func:`candidates`) is a key, so the count follows
        the motion. An int in ``2 .. n_frames``: exactly that many keys: the ends, then the
        most prominent fused candidates. If there are too few, more are added in this
        order until the count is met: candidates of the requested kinds that fusing
        removed (most prominent first; ``min_gap`` is then not kept), candidates of the
        other kinds, and finally the midpoint of the longest gap between keys, repeatedly.
    kinds, min_gap, smoothing, fps
        As in :func:`candidates` (times in seconds).

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64
        Sorted unique frame indices, including 0 and n_frames - 1.

    Raises
    ------
    ValueError
        If ``n_keys`` is not in ``2 .. n_frames``, or for unknown kinds.
    """
    curves = _as_curves(Y)
    n_frames = curves.shape[0]
    kinds = _check_kinds(kinds)
    if n_keys is not None:
        n_keys = check_n_keys(n_keys, n_frames)
    gap = _gap_frames(min_gap, fps)
    frames, prominence = _pooled(curves, kinds=kinds, smoothing=smoothing, fps=fps)
    keep = _fuse(frames, prominence, n_frames, gap)
    if n_keys is None:
        return frames[keep]

    chosen = _top(frames[keep], prominence[keep], n_keys)
    if chosen.size < n_keys:
        chosen = _add_by_prominence(chosen, frames[~keep], prominence[~keep], n_keys)
    if chosen.size < n_keys:
        others = tuple(k for k in KINDS if k not in kinds)
        if others:
            more_f, more_p = _pooled(curves, kinds=others, smoothing=smoothing, fps=fps)
            chosen = _add_by_prominence(chosen, more_f, more_p, n_keys)
    if chosen.size < n_keys:
        chosen = fill_longest_gaps(chosen, n_keys)
    return chosen


# --- internals -------------------------------------------------------------------------


def _as_curves(Y) -> np.ndarray:
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim == 1:
        Y = Y[:, None]
    if Y.ndim != 2:
        raise ValueError(f"Y must have shape (n_frames, n_curves), got shape {Y.shape}")
    if Y.shape[0] < 2:
        raise ValueError(f"need at least 2 frames, got {Y.shape[0]}")
    if not np.all(np.isfinite(Y)):
        raise ValueError("Y contains NaN or infinite values")
    return Y


def _check_kinds(kinds) -> tuple[str, ...]:
    if isinstance(kinds, str):
        kinds = (kinds,)
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise SettingsError(f"unknown candidate kind(s) {', '.join(map(repr, bad))}; choose from {', '.join(KINDS)}")
    return kinds


def _gap_frames(min_gap: float, fps: float) -> int:
    if min_gap is None or min_gap < 0:
        raise SettingsError(f"min_gap must be zero or more seconds, got {min_gap!r}")
    if fps is None or not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    return max(1, round(min_gap * fps))


def _pooled(Y, *, kinds, smoothing, fps) -> tuple[np.ndarray, np.ndarray]:
    """All candidates of ``kinds`` on all curves, plus the ends, one entry per frame.

    A frame found several times keeps its largest prominence.
    """
    kinds = _check_kinds(kinds)
    curves = characteristic_curves(Y, smoothing=smoothing, fps=fps)
    n_frames = curves.shape[0]
    scale = np.ptp(curves, axis=0).max()
    found_f, found_p = [np.array([0, n_frames - 1])], [np.array([np.inf, np.inf])]
    slopes = np.gradient(curves, axis=0) if n_frames >= 3 else np.zeros_like(curves)
    slope_scale = np.ptp(slopes, axis=0).max()
    for y, dy in zip(curves.T, slopes.T, strict=True):
        if "extrema" in kinds and scale > 0:
            f, p = _extrema(y)
            found_f.append(f)
            found_p.append(p / scale)
        if "zero_crossings" in kinds and scale > 0:
            f, p = _zero_crossings(y)
            found_f.append(f)
            found_p.append(p / scale)
        if "inflections" in kinds and slope_scale > 0:
            f, p = _extrema(dy)
            found_f.append(f)
            found_p.append(p / slope_scale)
    frames = np.concatenate(found_f).astype(np.int64)
    prominence = np.concatenate(found_p).astype(np.float64)
    best = np.full(n_frames, -np.inf)
    np.maximum.at(best, frames, prominence)
    frames = np.flatnonzero(best > -np.inf)
    return frames, best[frames]


def _extrema(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interior local maxima and minima of ``y`` and their topographic prominences."""
    from scipy.signal import find_peaks, peak_prominences

    out_f, out_p = [], []
    for sign in (1.0, -1.0):
        peaks, _ = find_peaks(sign * y)
        if peaks.size:
            out_f.append(peaks)
            out_p.append(peak_prominences(sign * y, peaks)[0])
    if not out_f:
        return np.empty(0, np.int64), np.empty(0)
    return np.concatenate(out_f), np.concatenate(out_p)


def _zero_crossings(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames where ``y`` changes sign, and the smaller peak |y| of the two lobes around."""
    sign = np.sign(y)
    nonzero = np.flatnonzero(sign != 0)
    if nonzero.size < 2:
        return np.empty(0, np.int64), np.empty(0)
    # Compare each nonzero sample with the next nonzero one, so an exact 0 between a + and
    # a - sample is one crossing, and a curve touching 0 without changing sign is none.
    change = np.flatnonzero(sign[nonzero[:-1]] != sign[nonzero[1:]])
    if change.size == 0:
        return np.empty(0, np.int64), np.empty(0)
    a, b = nonzero[change], nonzero[change + 1]
    # The crossing is the sample in [a, b] nearest to zero.
    frames = np.array(
        [a_ + int(np.argmin(np.abs(y[a_ : b_ + 1]))) for a_, b_ in zip(a, b, strict=True)], dtype=np.int64
    )
    # Lobe k spans from crossing k - 1 to crossing k; its size is its largest |y|.
    bounds = np.concatenate([[0], frames, [y.size - 1]])
    lobes = np.array([np.abs(y[bounds[k] : bounds[k + 1] + 1]).max() for k in range(bounds.size - 1)])
    return frames, np.minimum(lobes[:-1], lobes[1:])


def _order(frames: np.ndarray, prominence: np.ndarray) -> np.ndarray:
    """Indices by decreasing prominence, ties broken by earlier frame (deterministic)."""
    return np.lexsort((frames, -prominence))


def _fuse(frames: np.ndarray, prominence: np.ndarray, n_frames: int, gap: int) -> np.ndarray:
    """Boolean mask: greedy non-maximum suppression within ``gap`` frames."""
    keep = np.zeros(frames.size, dtype=bool)
    taken = np.zeros(n_frames, dtype=bool)
    for i in _order(frames, prominence):
        f = frames[i]
        lo, hi = max(0, f - gap + 1), min(n_frames, f + gap)
        # The ends are always kept, even when closer than the gap on a very short clip.
        if np.isinf(prominence[i]) or not taken[lo:hi].any():
            keep[i] = True
            taken[f] = True
    return keep


def _top(frames: np.ndarray, prominence: np.ndarray, n: int) -> np.ndarray:
    return np.sort(frames[_order(frames, prominence)[:n]])


def _add_by_prominence(chosen: np.ndarray, frames: np.ndarray, prominence: np.ndarray, n: int) -> np.ndarray:
    new = ~np.isin(frames, chosen)
    frames, prominence = frames[new], prominence[new]
    extra = frames[_order(frames, prominence)[: n - chosen.size]]
    return np.union1d(chosen, extra).astype(np.int64)


# --- the registry entry ------------------------------------------------------------------


def _select(x: Inputs, n_keys: int | None, /, **options) -> np.ndarray:
    return select_from_embedding(x.embedding, n_keys=n_keys, fps=x.fps, **options)


#: The options of the curves method.
OPTIONS = (
    Option(
        "kinds",
        "list",
        KINDS,
        "candidate kinds of the curves",
        choices=KINDS,
        what="candidate kind(s)",
        flag="--kinds",
        metavar="KINDS",
    ),
    Option(
        "min_gap",
        "float",
        DEFAULT_MIN_GAP,
        "candidates closer than this are fused, the more prominent kept",
        unit="s",
        low=0,
        rule="zero or more seconds",
        strict=True,
        flag="--min-gap",
        metavar="SECONDS",
    ),
    Option(
        "smoothing",
        "float",
        DEFAULT_SMOOTHING,
        "standard deviation of the Gaussian smoothing the curves (None or 0: none)",
        unit="s",
        low=0,
        none=True,
        rule="zero or more seconds",
    ),
)

SELECTOR = Selector(
    _select, needs=("embedding",), options=OPTIONS, own_count=True, summary="the paper's characteristic curves"
)
