"""numba kernels of the quaternion-distance selector (:mod:`keyposes.selection.quaternion`),
apart so that importing the selector loads no numba (they are imported on first use)."""

from __future__ import annotations

import numpy as np

from keyposes._jit import njit

__all__ = ["_distance", "_walk"]


@njit
def _distance(q, p, w, tw, a, b):
    d = 0.0
    for j in range(q.shape[1]):
        dot = abs(q[a, j, 0] * q[b, j, 0] + q[a, j, 1] * q[b, j, 1] + q[a, j, 2] * q[b, j, 2] + q[a, j, 3] * q[b, j, 3])
        d += w[j] * 2.0 * np.arccos(min(dot, 1.0))
    if tw != 0.0:
        dx = p[a, 0] - p[b, 0]
        dy = p[a, 1] - p[b, 1]
        dz = p[a, 2] - p[b, 2]
        d += tw * np.sqrt(dx * dx + dy * dy + dz * dz)
    return d


@njit
def _walk(q, p, w, tw, delta):
    """Keys of the forward walk for one threshold, and D(key, previous key) for each."""
    n = q.shape[0]
    keys = np.empty(n, dtype=np.int64)
    jump = np.empty(n)
    keys[0] = 0
    jump[0] = np.inf
    m = 1
    last = 0
    for t in range(1, n - 1):
        d = _distance(q, p, w, tw, t, last)
        if d > delta:
            keys[m] = t
            jump[m] = d
            m += 1
            last = t
    keys[m] = n - 1
    jump[m] = np.inf
    return keys[: m + 1], jump[: m + 1]
