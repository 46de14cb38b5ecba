"""Key-pose reduction in NumPy alone: what the Blender add-on runs inside Blender.

Why not the keyposes library itself for everything: keyposes needs numba, scipy, scikit-learn
and openTSNE, none of which Blender ships and all of which are heavy, platform-specific wheels
to bundle in an extension (Blender's extension platform wants one build per OS and CPU). The
add-on therefore works with NumPy alone, which Blender ships, and uses the library only for the
exact centimetre optimum, where it is installed in Blender's Python (``docs/export.md`` says
why that one is not re-implemented). The selectors are re-implemented here, following the
library's definitions to the letter (``tests/blender/test_blender_reduce.py`` checks that the keys are
the library's):

* ``uniform``: ``keyposes.selection.uniform.uniform_keys``.
* ``greedy``: ``keyposes.selection.greedy.greedy_keys`` (top-down split at the worst frame).
* ``optimal``: the dynamic programme of ``keyposes.selection.optimal`` for the total squared
  error of the linear rebuild, exact over all segments (no pruning: O(K N L) with ``L`` the
  longest segment allowed, every segment by default), on the library's ``positions`` features
  (joint positions relative to the root, then the root, cm).
* A centimetre budget is met as the library's ``fewest_keys`` (``search="bisect"``) meets
  it, the error being the largest joint distance (cm) between the pose and what Blender plays
  from the keys (:func:`.played.played_heads`).

What Blender plays, and the error measures, are in :mod:`.played`.

The exact centimetre optimum (``--method optimal --max-error E``) is the library's own (see
``docs/export.md``: the add-on imports ``keyposes`` when it is installed in Blender's Python).

A new count method is one more entry in :data:`METHODS` and one function of the same signature.

This module imports no ``bpy``, so it is tested in the project's own test suite too.
"""

from __future__ import annotations

import heapq

import numpy as np

__all__ = [
    "METHODS",
    "positions_features",
    "uniform_keys",
    "forced_rows",
    "most_keys",
    "greedy_keys",
    "OptimalLayers",
    "fewest_keys",
    "repair",
]

METHODS = ("optimal", "greedy", "uniform")


def _check(n_keys: int, n_frames: int) -> int:
    n_keys = int(n_keys)
    if n_frames < 2:
        raise ValueError(f"an action needs at least 2 frames to have key poses, this one has {n_frames}")
    if not 2 <= n_keys <= n_frames:
        raise ValueError(f"the key count must be between 2 and the number of frames ({n_frames}), got {n_keys}")
    return n_keys


def positions_features(positions_cm) -> np.ndarray:
    """keyposes' ``positions`` features: joints relative to the root, then the root path.

    Parameters
    ----------
    positions_cm : array_like of shape (n_frames, n_joints, 3)

    Returns
    -------
    ndarray of shape (n_frames, 3 n_joints)
    """
    p = np.asarray(positions_cm, dtype=np.float64)
    root = p[:, :1, :]
    return np.concatenate([(p[:, 1:, :] - root).reshape(p.shape[0], -1), root[:, 0, :]], axis=1)


def uniform_keys(n_frames: int, n_keys: int, *, min_spacing: int = 1, forced=None) -> np.ndarray:
    """``round(i (n_frames - 1) / (n_keys - 1))``, halves up, as the library's ``uniform``.

    With ``forced`` rows (the first and last are added), the keys beside them go one at a time
    to the stretch between forced rows whose gaps are then the longest (ties: the earliest),
    and are spaced evenly in each stretch, so the longest gap is as short as it can be; without
    forced rows that is the formula above. A ``ValueError`` when ``n_keys`` cannot hold the
    forced rows or when a gap would be shorter than ``min_spacing`` frames.
    """
    n_keys = _check(n_keys, n_frames)
    f = forced_rows(forced, n_frames)
    if n_keys < f.size:
        raise ValueError(f"{n_keys} keys cannot hold the {f.size} forced keys (the first and last frame included)")
    lengths = np.diff(f).astype(np.float64)
    inner = np.zeros(lengths.size, dtype=np.int64)
    for _ in range(n_keys - f.size):
        inner[int(np.argmax(lengths / (inner + 1)))] += 1
    if np.any(np.floor(lengths / (inner + 1)) < min_spacing):  # each gap is the floor or the ceiling
        raise ValueError(f"{n_keys} keys at least {min_spacing} frames apart do not fit in {n_frames} frames "
                         f"with {f.size} forced keys")
    keys = [int(f[0])]
    for a, length, c in zip(f[:-1], lengths, inner, strict=True):
        i = np.arange(1, c + 2, dtype=np.float64)
        keys.extend(int(a) + np.floor(i * length / (c + 1) + 0.5).astype(np.int64))
    return np.array(keys, dtype=np.int64)


def forced_rows(forced, n_frames: int) -> np.ndarray:
    """Sorted unique rows that must be keys, the first and last row added (int64)."""
    rows = np.asarray([] if forced is None else forced, dtype=np.int64).reshape(-1)
    if rows.size and (rows.min() < 0 or rows.max() > n_frames - 1):
        raise ValueError(f"a forced key is outside the {n_frames} frames")
    return np.union1d(rows, [0, n_frames - 1]).astype(np.int64)


def most_keys(n_frames: int, forced=None, min_spacing: int = 1) -> int:
    """The largest key count that holds the forced rows with no two keys closer than
    ``min_spacing`` frames."""
    f = forced_rows(forced, n_frames)
    return int(1 + sum(int(d) // int(min_spacing) for d in np.diff(f)))


def greedy_keys(X, n_keys: int, *, min_spacing: int = 1, forced=None) -> np.ndarray:
    """Split the segment whose worst frame is farthest from the chord, at that frame.

    Starts from the ``forced`` rows (the first and last added); a segment is split only at a
    frame at least ``min_spacing`` from both its ends (the worst such frame). A ``ValueError``
    when no segment can be split before ``n_keys`` is reached.
    """
    X = np.asarray(X, dtype=np.float64)
    n = X.shape[0]
    n_keys = _check(n_keys, n)
    m = int(min_spacing)
    keys = [int(k) for k in forced_rows(forced, n)]
    if n_keys < len(keys):
        raise ValueError(f"{n_keys} keys cannot hold the {len(keys)} forced keys (the first and last frame included)")

    def worst(i, j):
        a = (np.arange(i + m, j - m + 1) - i)[:, None] / (j - i)
        err = X[i + m:j - m + 1] - (1.0 - a) * X[i] - a * X[j]
        e = np.einsum("ij,ij->i", err, err)
        t = int(np.argmax(e))
        return float(e[t]), i + m + t

    heap: list = []

    def push(i, j):
        if j - i >= max(2, 2 * m):
            e, t = worst(i, j)
            heapq.heappush(heap, (-e, i, j, t))

    for i, j in zip(keys[:-1], keys[1:], strict=True):
        push(i, j)
    while len(keys) < n_keys:
        if not heap:
            raise ValueError(f"{n_keys} keys at least {m} frames apart do not fit in {n} frames")
        _, i, j, t = heapq.heappop(heap)
        keys.append(t)
        push(i, t)
        push(t, j)
    return np.sort(np.array(keys, dtype=np.int64))


class OptimalLayers:
    """The keys minimising the total squared error of the linear rebuild, for every count.

    Layers (one per count) are computed on demand and kept, so asking for 40 keys after 20
    costs only the layers from 21 to 40.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
    max_segment : int, optional
        Longest segment (frames between two keys) allowed; every segment by default, which is
        exact. A shorter limit bounds the work at O(K N max_segment).
    min_spacing : int
        Shortest segment allowed (no two keys closer); still exact over the key sets that keep it.
    forced : array_like of int, optional
        Rows every key set holds: a segment with a forced row strictly inside costs infinity,
        so the optimum is exact over the key sets holding them.
    """

    def __init__(self, X, max_segment: int | None = None, *, min_spacing: int = 1, forced=None):
        X = np.asarray(X, dtype=np.float64)
        X = X - X.mean(axis=0)  # centred: the prefix sums below then lose less to cancellation
        n = X.shape[0]
        if n < 2:
            raise ValueError("an action needs at least 2 frames")
        self.n = n
        self.L = n - 1 if max_segment is None else int(max(1, min(max_segment, n - 1)))
        self.cost = self._costs(X, self.L)  # (n, L + 1): cost[j, l] of the segment (j - l, j)
        self.cost[:, 1:min(int(min_spacing), self.L + 1)] = np.inf
        inside = np.zeros(n + 1, dtype=np.int64)  # inside[k]: forced rows below k, 0 and n-1 aside
        f = forced_rows(forced, n)[1:-1]
        np.add.at(inside, f + 1, 1)
        inside = np.cumsum(inside)
        j = np.arange(n)[:, None]
        i = j - np.arange(self.L + 1)[None, :]
        crosses = (i >= 0) & (inside[j] - inside[np.clip(i + 1, 0, n)] > 0)
        self.cost[crosses] = np.inf
        self.n_forced, self.min_spacing = f.size + 2, int(min_spacing)
        best = np.full(n, np.inf)
        best[0] = 0.0
        self.best = [np.full(n, np.inf), best]  # best[k][j]: k keys, the last at j
        self.back: list[np.ndarray] = [np.zeros(n, np.int64), np.zeros(n, np.int64)]

    @staticmethod
    def _costs(X, L):
        n = X.shape[0]
        t = np.arange(n, dtype=np.float64)
        zero = np.zeros((1, X.shape[1]))
        P = np.concatenate([zero, np.cumsum(X, axis=0)])  # P[k] = sum of x_t, t < k
        Q = np.concatenate([zero, np.cumsum(t[:, None] * X, axis=0)])
        R = np.concatenate([[0.0], np.cumsum(np.einsum("ij,ij->i", X, X))])
        cost = np.full((n, L + 1), np.inf)
        for length in range(1, L + 1):
            j = np.arange(length, n)
            i = j - length
            m = length - 1  # frames strictly inside
            if m == 0:
                cost[j, length] = 0.0
                continue
            xi, d = X[i], X[j] - X[i]
            S1 = P[j] - P[i + 1]
            T1 = Q[j] - Q[i + 1]
            S2 = R[j] - R[i + 1]
            # sum |x_t - x_i - a_t d|^2 with a_t = (t - i) / length, expanded over prefix sums
            A = S2 - 2.0 * np.einsum("ij,ij->i", xi, S1) + m * np.einsum("ij,ij->i", xi, xi)
            B = np.einsum("ij,ij->i", (T1 - i[:, None] * S1) - xi * (m * (m + 1) / 2.0), d) / length
            C = np.einsum("ij,ij->i", d, d) * (m * (m + 1) * (2 * m + 1) / (6.0 * length * length))
            cost[j, length] = np.maximum(A - 2.0 * B + C, 0.0)
        return cost

    def _grow(self, k: int) -> None:
        n, L = self.n, self.L
        j = np.arange(n)
        lengths = np.arange(1, L + 1)
        while len(self.best) <= k:
            prev = self.best[-1]
            starts = j[:, None] - lengths[None, :]  # (n, L)
            ok = starts >= 0
            total = np.where(ok, prev[np.maximum(starts, 0)] + self.cost[:, 1:], np.inf)
            arg = np.argmin(total, axis=1)  # the first minimum: the shortest last segment
            self.best.append(total[j, arg])
            self.back.append(starts[j, arg])

    def keys(self, n_keys: int) -> np.ndarray:
        """The optimal ``n_keys`` keys, sorted int64."""
        n_keys = _check(n_keys, self.n)
        self._grow(n_keys)
        if n_keys < self.n_forced:
            raise ValueError(f"{n_keys} keys cannot hold the {self.n_forced} forced keys (the first and last frame "
                             f"included)")
        if not np.isfinite(self.best[n_keys][self.n - 1]):
            raise ValueError(f"{n_keys} keys cannot cover {self.n} frames with segments of {self.min_spacing} to "
                             f"{self.L} frames between the forced keys")
        out = np.empty(n_keys, dtype=np.int64)
        jj = self.n - 1
        for k in range(n_keys, 0, -1):
            out[k - 1] = jj
            jj = int(self.back[k][jj])
        return out

    def sse(self, n_keys: int) -> float:
        """The optimal total squared error with ``n_keys`` keys."""
        self._grow(n_keys)
        return float(self.best[n_keys][self.n - 1])


def fewest_keys(select_by_count, error_of_keys, max_error: float, *, n_max: int, n_min: int = 2):
    """The library's ``fewest_keys(..., search="bisect")``: counts n_min, +1, +3, +7, ... then bisection.

    Returns
    -------
    keys : ndarray of int64
        Within the budget.

    Raises
    ------
    ValueError
        When even ``n_max`` keys exceed it.
    """
    cache: dict[int, tuple[np.ndarray, float]] = {}

    def ok(n):
        if n not in cache:
            keys = np.asarray(select_by_count(n), dtype=np.int64)
            cache[n] = (keys, float(error_of_keys(keys)))
        return cache[n][1] <= max_error

    lo, step, hi = None, 1, n_min
    while not ok(hi):
        if hi == n_max:
            raise ValueError(f"even {n_max} keys exceed {max_error} cm (error {cache[n_max][1]:.4g} cm)")
        lo, hi = hi, min(n_max, hi + step)
        step *= 2
    if lo is not None:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(mid):
                hi = mid
            else:
                lo = mid
    return cache[hi][0]


def repair(keys, max_error_cm: float, segment_error, *, exhaustive: int = 48, min_spacing: int = 1) -> np.ndarray:
    """Keys added only inside the segments whose played error is over the budget.

    Each such segment ``(i, j)`` gets the fewest keys inside it that bring every part within
    the budget (a breadth-first search over its frames, every sub-segment tried) when it spans
    at most ``exhaustive`` frames; a longer one is split at its middle first and its halves
    repaired. The other segments are kept, so a key set that was within the budget is
    returned unchanged.

    Parameters
    ----------
    keys : array_like of int
        Sorted rows, first 0 and last n_frames - 1.
    segment_error : callable (a, b) -> float
        The played error of the segment between keys ``a < b`` (:func:`segment_error_cm`).
    min_spacing : int
        Keys added are at least this many frames from every other key (the search keeps only
        sub-segments this long; a long segment is split at its middle only when both halves are
        at least twice this long).
    """
    keys = [int(k) for k in keys]
    m = int(min_spacing)
    exhaustive = max(int(exhaustive), 4 * m)
    out = [keys[0]]

    def fix(i, j):
        if segment_error(i, j) <= max_error_cm:
            return [j]
        if j - i > exhaustive:
            mid = (i + j) // 2
            return fix(i, mid) + fix(mid, j)
        # breadth-first search: level[f] = fewest segments from i to f
        parent = {i: None}
        frontier = [i]
        while j not in parent:
            nxt = []
            for a in frontier:
                for b in range(j, a + m - 1, -1):
                    if b != j and j - b < m:
                        continue
                    if b not in parent and segment_error(a, b) <= max_error_cm:
                        parent[b] = a
                        nxt.append(b)
            if not nxt:
                raise ValueError(f"frames {i}..{j} cannot be brought within {max_error_cm} cm")
            frontier = nxt
        path, f = [], j
        while f != i:
            path.append(f)
            f = parent[f]
        return path[::-1]

    for i, j in zip(keys[:-1], keys[1:], strict=True):
        out.extend(fix(i, j))
    return np.array(out, dtype=np.int64)
