"""Top-down curve simplification (Lim & Thalmann 2001).

Start with the two end frames; repeatedly split the segment whose worst frame is farthest
from its linear interpolation, at that frame, until the count is met. The keys for ``K``
are a prefix of the splits for ``K + 1`` (nested), so the error falls with the count.
"""

from __future__ import annotations

import heapq

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.selection._protocol import Inputs, Selector

__all__ = ["SELECTOR", "greedy_keys"]


def _worst(X, i, j):
    """(squared error, frame) of the worst interior frame of segment (i, j); j - i >= 2."""
    a = (np.arange(i + 1, j) - i)[:, None] / (j - i)
    err = X[i + 1 : j] - (1.0 - a) * X[i] - a * X[j]
    e = np.einsum("ij,ij->i", err, err)
    t = int(np.argmax(e))  # first of equal maxima: deterministic
    return float(e[t]), i + 1 + t


def greedy_keys(X, n_keys: int) -> np.ndarray:
    """Greedy split keys of a feature matrix.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
    n_keys : int
        ``2 <= n_keys <= n_frames``.

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64, sorted
    """
    X = np.asarray(X, dtype=np.float64)
    n = X.shape[0]
    n_keys = check_n_keys(n_keys, n)
    keys = [0, n - 1]
    # (-worst squared error, start, end, frame); ties go to the earliest segment
    heap: list[tuple[float, int, int, int]] = []

    def push(i, j):
        if j - i >= 2:
            e, t = _worst(X, i, j)
            heapq.heappush(heap, (-e, i, j, t))

    push(0, n - 1)
    while len(keys) < n_keys:
        _, i, j, t = heapq.heappop(heap)
        keys.append(t)
        push(i, t)
        push(t, j)
    return np.sort(np.array(keys, dtype=np.int64))


def _select(x: Inputs, n_keys: int, /) -> np.ndarray:
    return greedy_keys(x.features, n_keys)


SELECTOR = Selector(_select, needs=("features",))
