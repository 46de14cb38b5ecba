"""Key-frame selectors: ``SELECTORS[name](clip, *, n_keys, **options) -> keys``.

Every selector takes a :class:`keyposes.clip.Clip` and returns a sorted, unique int64 array
of frame indices that holds the first and the last frame, with exactly ``n_keys`` entries
(``curves``, the paper's method, may also choose its own count with ``n_keys=None``). The
registry is a plain dict: importing this package registers nothing anywhere else.
"""

from __future__ import annotations

import numpy as np

from keyposes.selection import greedy, optimal, quaternion, saliency, uniform
from keyposes.selection._common import check_n_keys

__all__ = ["SELECTORS", "check_n_keys", "n_keys_for_rate", "select"]


def _curves(clip, *, n_keys=None, **options):
    """The paper's method (t-SNE characteristic curves); see :mod:`keyposes.selection.curves`."""
    # imported on use: it pulls in the embeddings, and the registry must work without it
    from keyposes.selection import curves

    return curves.select(clip, n_keys=n_keys, **options)


SELECTORS = {
    "curves": _curves,
    "uniform": uniform.select,
    "saliency": saliency.select,
    "quaternion": quaternion.select,
    "greedy": greedy.select,
    "optimal": optimal.select,
}


def n_keys_for_rate(key_rate: float, n_frames: int) -> int:
    """``round(key_rate * n_frames)``, at least 2 and at most ``n_frames``.

    Parameters
    ----------
    key_rate : float
        Fraction of the frames, ``0 < key_rate <= 1``.
    """
    if not 0 < key_rate <= 1:
        raise ValueError(f"key_rate must be a fraction of the frames in (0, 1], got {key_rate!r}")
    return int(min(n_frames, max(2, np.floor(key_rate * n_frames + 0.5))))


def select(clip, method: str, *, n_keys: int | None = None, key_rate: float | None = None,
           **options) -> np.ndarray:
    """Key frames of ``clip`` by ``method``, for a count or a rate.

    Parameters
    ----------
    clip : keyposes.clip.Clip
    method : str
        A key of :data:`SELECTORS`.
    n_keys : int, optional
        ``2 <= n_keys <= clip.n_frames``.
    key_rate : float, optional
        Fraction of the frames; becomes ``n_keys`` by :func:`n_keys_for_rate`. At most one of
        ``n_keys`` and ``key_rate``; neither only for ``"curves"`` (its own count).
    **options
        Passed to the selector.

    Returns
    -------
    keys : ndarray of int64, sorted, unique, with the first and last frame
    """
    if method not in SELECTORS:
        raise ValueError(f"unknown selection method {method!r}; choose one of {', '.join(SELECTORS)}")
    if n_keys is not None and key_rate is not None:
        raise ValueError("give n_keys or key_rate, not both")
    if key_rate is not None:
        n_keys = n_keys_for_rate(key_rate, clip.n_frames)
    if n_keys is None:
        if method != "curves":
            raise ValueError(f"method {method!r} needs n_keys or key_rate")
    else:
        n_keys = check_n_keys(n_keys, clip.n_frames)
    keys = np.asarray(SELECTORS[method](clip, n_keys=n_keys, **options), dtype=np.int64)
    if n_keys is not None and keys.shape != (n_keys,):
        raise RuntimeError(f"selector {method!r} returned {keys.shape[0]} keys, not {n_keys}")
    return keys
