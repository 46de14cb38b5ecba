"""How a short list of keys is topped up, for the selectors that find fewer candidates than keys
(the rule of a valid count is :func:`keyposes.budget.check_n_keys`)."""

from __future__ import annotations

import numpy as np

__all__ = ["fill_longest_gaps"]


def fill_longest_gaps(keys, n_keys: int) -> np.ndarray:
    """``keys`` plus the midpoint of the longest gap, repeatedly, until there are ``n_keys``.

    Ties go to the earliest gap, so the result is deterministic. Returns sorted int64.
    """
    keys = sorted(int(k) for k in keys)
    while len(keys) < n_keys:
        gaps = np.diff(keys)
        i = int(np.argmax(gaps))
        keys.insert(i + 1, keys[i] + int(gaps[i]) // 2)
    return np.asarray(keys, dtype=np.int64)
