"""What the optimum's modules share, without numba: the channel objectives' names, the
back-tracking of a path and the rule of a segment cap (``max_segment``)."""

from __future__ import annotations

import numpy as np

__all__ = ["CHANNEL_OBJECTIVES", "NORMS", "backtrack", "segment_cap"]

#: The objectives of :func:`keyposes.selection.optimal.channels.optimal_path`.
CHANNEL_OBJECTIVES = ("sse", "max")
#: Its frame errors for ``"max"``: Euclidean over the features, or the largest absolute one.
NORMS = ("l2", "linf")


def backtrack(back: np.ndarray, n_frames: int, n_keys: int) -> np.ndarray:
    """The keys of the best path with ``n_keys`` keys ending on the last frame.

    Parameters
    ----------
    back : ndarray of shape (max_keys + 1, n_frames), int
        ``back[k, j]``: the key before ``j`` on the best path of ``k`` keys ending at ``j``.
    n_frames : int
    n_keys : int
        ``2 <= n_keys <= max_keys`` (checked by the caller).

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64
        Sorted, from frame 0 to ``n_frames - 1``.

    Examples
    --------
    >>> back = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 1]])
    >>> backtrack(back, 4, 3).tolist()
    [0, 1, 3]
    """
    keys = np.empty(n_keys, dtype=np.int64)
    j = n_frames - 1
    for k in range(n_keys, 0, -1):
        keys[k - 1] = j
        j = back[k, j]
    return keys


def segment_cap(max_segment, n_frames: int) -> int:
    """The longest segment a programme considers: ``max_segment`` frames, at most the clip
    (``n_frames - 1``, also for ``None``, no cap). ``ValueError`` unless a positive whole number.

    Examples
    --------
    >>> segment_cap(None, 100), segment_cap(20, 100), segment_cap(500, 100)
    (99, 20, 99)
    """
    if max_segment is None:
        return n_frames - 1
    if isinstance(max_segment, bool) or int(max_segment) != max_segment or max_segment < 1:
        raise ValueError(f"max_segment must be a positive whole number of frames, got {max_segment!r}")
    return min(int(max_segment), n_frames - 1)
