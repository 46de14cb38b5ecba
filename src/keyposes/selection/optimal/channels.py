"""Optimal key frames under linear interpolation, by dynamic programming over segments.

Keys ``0 = k_0 < k_1 < ... < k_{K-1} = N - 1`` cut the clip into ``K - 1`` segments; the
frames inside a segment are rebuilt by linear interpolation between its two keys. With a
segment cost ``c(i, j)``,

    best(k, j) = min over i < j of  best(k - 1, i) (+ or max) c(i, j),

and one pass over ``k = 2 .. max_keys`` gives the optimum for every count at once
(``best(k, N - 1)``). Two objectives:

``"sse"``
    total squared error, ``c(i, j) = sum_t |x_t - (1 - a) x_i - a x_j|^2`` with
    ``a = (t - i) / (j - i)``, from prefix sums in O(D) per segment.
``"max"``
    the worst frame error, ``c(i, j) = max_t |x_t - (1 - a) x_i - a x_j|`` (Euclidean over
    the features, or the largest absolute feature error with ``norm="linf"``).

The "sse" pass is exact without trying every (k, i, j). Segments of up to ``L`` frames (the
band, 32 by default) are always tried. A longer segment (i, j) is tried only where a lower
bound says it could beat the best found so far:

    c(i, j) >= A_j(i + 1 .. j - 1) >= A_j(j - o .. j - 1)   for every i < j - o,

where ``A_j(a .. b)`` is the residual of frames a..b fitted by the best line through
``(j, x_j)`` (the chord is one such line, and a fit over more frames is never better).
Start frames are grouped by segment length into ranges (lengths ``(o_m, o_m+1]``, growing
by 25 %); a range is skipped when ``min(best(k - 1, .) over it) + A_j(j - o_m .. j - 1)``
reaches the best so far, the minimum coming from a sparse table in O(1). Skipping only
segments that provably cannot win keeps every ``best(k, j)`` exact. The long costs come
from a table of every segment when it fits in memory (three BLAS products, see
:func:`_sse_table`), else from the O(D) formula with the ranges bisected under the same
bound. See ``docs/selectors.md`` for the argument, the complexity and the timings.

The numba kernels are in :mod:`keyposes.selection.optimal._channel_kernels`, the brute-force
oracles the tests check them against in :mod:`keyposes.selection.optimal.reference`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.selection.optimal._channel_kernels import (
    _fewest_max,
    _long_offsets,
    _long_segment_floor,
    _max_layers,
    _prefix_sums,
    _range_bounds,
    _sse_band,
    _sse_layers,
    _sse_table,
)
from keyposes.selection.optimal._common import CHANNEL_OBJECTIVES, NORMS, backtrack, segment_cap

__all__ = ["NORMS", "OBJECTIVES", "OptimalPath", "fewest_keys_max", "fewest_keys_sse", "optimal_path"]

OBJECTIVES = CHANNEL_OBJECTIVES
# bounds are shrunk by this factor so that rounding can never prune the true optimum
_SLACK = 1.0 - 1e-9
# segments up to this many frames are all tried; longer ones only where the bound allows
_BAND = 32


@dataclass(frozen=True, eq=False)
class OptimalPath:
    """The optimum for every count from 2 to ``max_keys``, from one dynamic programme.

    Attributes
    ----------
    objective : str
        ``"sse"`` or ``"max"``.
    norm : str
        Frame error for ``"max"``: ``"l2"`` or ``"linf"``.
    errors : ndarray of shape (max_keys + 1,)
        ``errors[k]`` is the optimal objective with ``k`` keys (``nan`` for ``k < 2``), in the
        units of the features squared (``"sse"``) or as they are (``"max"``).
    exact : bool
        ``False`` only when a user ``max_segment`` restricted the segments.
    max_segment : int or None
        The user's restriction, if any.
    n_frames : int
    exact_counts : ndarray of shape (max_keys + 1,), bool
        ``exact_counts[k]``: ``errors[k]`` is proved to be the optimum over *all* key sets, not
        only those with segments of at most ``max_segment`` frames (always without a cap). With a
        cap, ``"sse"`` only: every segment longer than the cap costs at least
        ``min_j A_j(j - max_segment .. j - 1)`` (the anchored residual of its last ``max_segment``
        interior frames), so a count whose capped optimum is below that cannot be beaten by
        a key set using one. The ``"max"`` objective is never certified under a cap.
    """

    objective: str
    norm: str
    errors: np.ndarray
    exact: bool
    max_segment: int | None
    n_frames: int
    exact_counts: np.ndarray
    _back: np.ndarray  # (max_keys + 1, n_frames) int32: previous key of the best path

    @property
    def max_keys(self) -> int:
        return self.errors.shape[0] - 1

    def keys(self, n_keys: int) -> np.ndarray:
        """The optimal keys for ``n_keys`` (2 <= n_keys <= max_keys), sorted int64."""
        n_keys = check_n_keys(n_keys, self.n_frames)
        if n_keys > self.max_keys:
            raise ValueError(f"n_keys={n_keys} exceeds max_keys={self.max_keys} of this path")
        if not np.isfinite(self.errors[n_keys]):
            raise ValueError(f"no {n_keys} keys cover the clip with max_segment={self.max_segment}")
        return backtrack(self._back, self.n_frames, n_keys)


def _as_matrix(X):
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 2:
        raise ValueError(f"X must have shape (n_frames >= 2, n_features), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values")
    return np.ascontiguousarray(X)


def _check_objective(objective, norm):
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    if norm not in NORMS:
        raise ValueError(f"unknown norm {norm!r}; choose one of {', '.join(NORMS)}")


def optimal_path(
    X,
    *,
    max_keys: int,
    objective: str = "sse",
    norm: str = "l2",
    max_segment: int | None = None,
    band: int | None = None,
    table_bytes: int = 512 * 2**20,
) -> OptimalPath:
    """Optimal keys for every count from 2 to ``max_keys``, in one pass.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
        The frames to rebuild (e.g. ``clip.channels``: degrees and file units).
    max_keys : int
        Largest count wanted, ``2 <= max_keys <= n_frames``.
    objective : {"sse", "max"}
        Total squared error, or the worst frame error.
    norm : {"l2", "linf"}
        Frame error for ``"max"``: Euclidean over the features, or the largest absolute
        feature error (a channel-error budget). Ignored for ``"sse"``.
    max_segment : int, optional
        Longest segment allowed, in frames. Binds the answer (``exact=False``) unless
        ``None``, the default.
    band : int, optional
        ``"sse"`` only: segments of up to this many frames are all tried (a speed knob that
        never changes the answer; default 32).
    table_bytes : int
        ``"sse"`` only: the cost of every long segment is tabulated (``8 n_frames^2`` bytes)
        when that fits in this many bytes, and computed where needed otherwise (slower for
        small counts, same answer).

    Returns
    -------
    OptimalPath
        ``.keys(k)`` and ``.errors[k]`` for every ``2 <= k <= max_keys``.
    """
    X = _as_matrix(X)
    n = X.shape[0]
    max_keys = check_n_keys(max_keys, n, name="max_keys")
    _check_objective(objective, norm)
    max_seg = segment_cap(max_segment, n)
    exact = max_seg >= n - 1
    if objective == "sse":
        sums = _prefix_sums(X)
        L = int(min(_BAND if band is None else max(1, band), max_seg))
        long_allowed = max_seg > L
        if long_allowed:
            offsets = _long_offsets(L, max_seg)
            V = _range_bounds(sums, offsets)
        else:
            offsets = np.array([L, L + 1], dtype=np.int64)
            V = np.full((n, 2), np.inf)  # an infinite bound: no long segment is ever tried
        full = long_allowed and n * n * 8 <= table_bytes
        table = _sse_table(sums, L) if full else np.zeros((1, 1))
        W = L if full else int(min(max_seg, max(L, table_bytes // (8 * n) - 1)))
        # without the full table, every segment of up to W frames is tabulated in a band of n (W + 1)
        # costs (O(n W D) time, within table_bytes): with a max_segment that fits, every cost is a lookup
        band_costs = _sse_band(sums, W)
        errors, back, _ = _sse_layers(sums, (band_costs, table), (offsets, V), L, max_keys, max_seg, _SLACK)
    else:
        errors, back = _max_layers(X, max_keys, max_seg, norm == "linf")
    if not np.isfinite(errors[max_keys]):
        raise ValueError(f"max_segment={max_segment} frames is too short to cover {n} frames with {max_keys} keys")
    certified = np.zeros(max_keys + 1, dtype=bool)
    if exact:
        certified[2:] = np.isfinite(errors[2:])
    elif objective == "sse":
        floor = _long_segment_floor(sums, max_seg) * _SLACK
        certified[2:] = np.isfinite(errors[2:]) & (errors[2:] <= floor)
    return OptimalPath(objective, norm, errors, exact, max_segment, n, certified, back)


def fewest_keys_max(X, max_error: float, *, norm: str = "l2", max_segment: int | None = None):
    """The fewest keys whose worst frame error (``"max"`` objective) is <= ``max_error``.

    Exact: a breadth-first search over frames, where ``i -> j`` is an edge when every frame
    strictly between rebuilds within ``max_error``; the first level that reaches the last
    frame is the fewest keys. Adjacent frames always qualify, so an answer always exists.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
    max_error : float
        In the units of ``X`` (degrees for rotation channels with ``norm="linf"``).

    Returns
    -------
    keys : ndarray of int64, sorted, with the first and last frame
    """
    X = _as_matrix(X)
    if not max_error >= 0:
        raise ValueError(f"max_error must be >= 0, got {max_error!r}")
    _check_objective("max", norm)
    max_seg = segment_cap(max_segment, X.shape[0])
    parent = _fewest_max(X, float(max_error), max_seg, norm == "linf")
    keys = [X.shape[0] - 1]
    while keys[-1] != 0:
        keys.append(int(parent[keys[-1]]))
    return np.array(keys[::-1], dtype=np.int64)


def fewest_keys_sse(X, max_sse: float, *, n_max: int) -> np.ndarray:
    """The fewest keys (up to ``n_max``) whose optimal squared error is <= ``max_sse`` (exact).

    One :func:`optimal_path` pass gives the optimum for every
    count, so the first count within budget is read off directly.
    """
    path = optimal_path(X, max_keys=n_max, objective="sse")
    within = np.nonzero(path.errors[2:] <= max_sse)[0]
    if within.size == 0:
        raise ValueError(f"even {n_max} keys exceed max_sse={max_sse} (best {path.errors[n_max]:.6g})")
    return path.keys(int(within[0]) + 2)
