"""Uniform sampling, and the count check every selector shares."""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["check_n_keys", "select"]


def check_n_keys(n_keys, n_frames: int, *, name: str = "n_keys") -> int:
    """``n_keys`` as an int, or a ``ValueError`` saying what is allowed.

    A count must be a whole number with ``2 <= n_keys <= n_frames`` (the first and the last
    frame are always keys, and no frame is a key twice).
    """
    if isinstance(n_keys, bool) or not isinstance(n_keys, numbers.Integral):
        if isinstance(n_keys, numbers.Real) and float(n_keys).is_integer():
            n_keys = int(n_keys)
        else:
            raise ValueError(f"{name} must be a whole number, got {n_keys!r}")
    n_keys = int(n_keys)
    if n_frames < 2:
        raise ValueError(f"a clip needs at least 2 frames to have key frames, this one has {n_frames}")
    if not 2 <= n_keys <= n_frames:
        raise ValueError(f"{name} must be between 2 and the number of frames ({n_frames}), got {n_keys}")
    return n_keys


def uniform_keys(n_frames: int, n_keys: int) -> np.ndarray:
    """``k_i = round(i (n_frames - 1) / (n_keys - 1))``, halves rounded up, int64."""
    n_keys = check_n_keys(n_keys, n_frames)
    i = np.arange(n_keys, dtype=np.float64)
    # floor(x + 0.5) rather than np.round: banker's rounding is not monotone in spacing,
    # round-half-up keeps the keys distinct whenever the spacing is at least one frame
    return np.floor(i * (n_frames - 1) / (n_keys - 1) + 0.5).astype(np.int64)


def select(clip, *, n_keys: int) -> np.ndarray:
    """Evenly spaced keys.

    Parameters
    ----------
    clip : keyposes.clip.Clip
    n_keys : int
        ``2 <= n_keys <= clip.n_frames``.

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64
        ``round(i (N - 1) / (n_keys - 1))`` for ``i = 0 .. n_keys - 1``.
    """
    return uniform_keys(clip.n_frames, n_keys)
