"""Uniform sampling: evenly spaced keys (the baseline every comparison includes)."""

from __future__ import annotations

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.selection._protocol import Inputs, Selector

__all__ = ["SELECTOR", "uniform_keys"]


def uniform_keys(n_frames: int, n_keys: int) -> np.ndarray:
    """``k_i = round(i (n_frames - 1) / (n_keys - 1))``, halves rounded up, int64.

    Examples
    --------
    >>> uniform_keys(11, 3).tolist()
    [0, 5, 10]
    """
    n_keys = check_n_keys(n_keys, n_frames)
    i = np.arange(n_keys, dtype=np.float64)
    # floor(x + 0.5) rather than np.round: banker's rounding is not monotone in spacing,
    # round-half-up keeps the keys distinct whenever the spacing is at least one frame
    return np.floor(i * (n_frames - 1) / (n_keys - 1) + 0.5).astype(np.int64)


def _select(x: Inputs, n_keys: int, /) -> np.ndarray:
    return uniform_keys(x.n_frames, n_keys)


SELECTOR = Selector(_select)
