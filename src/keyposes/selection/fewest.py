"""The fewest keys that meet an error budget.

The rebuild error is not monotone in the count, not even for the optimum: for the 1-D
clip ``0, 1, -1, 0`` the two end keys give a squared error of 2, and every third key makes
it 2.25 (the chord through the extra key overshoots the other frame). So a bisection over
the count finds *a* count that meets the budget with one fewer failing, and only a scan
upward from ``n_min`` finds the first count that meets it. Both are offered; for the
``optimal`` selector the answers are exact and cheap
(:func:`keyposes.selection.optimal.channels.fewest_keys_max` and ``fewest_keys_sse``, and
:func:`keyposes.selection.optimal.positions.fewest_keys`); this generic search serves the others.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from keyposes.errors import SettingsError

__all__ = ["fewest_keys"]


def fewest_keys(
    select_by_count: Callable[[int], np.ndarray],
    error_of_keys: Callable[[np.ndarray], float],
    max_error: float,
    *,
    n_min: int = 2,
    n_max: int,
    search: str = "bisect",
) -> np.ndarray:
    """Keys from ``select_by_count`` with ``error_of_keys(keys) <= max_error`` and few keys.

    Parameters
    ----------
    select_by_count : callable
        ``n -> keys`` for ``n_min <= n <= n_max``.
    error_of_keys : callable
        ``keys -> error``, in the units of ``max_error``.
    max_error : float
    n_min, n_max : int
        The counts to consider.
    search : {"bisect", "scan"}
        ``"bisect"``: counts ``n_min, n_min + 1, n_min + 3, n_min + 7, ...`` until one meets
        the budget, then bisection down to the count below. O(log n) calls. ``"scan"``:
        every count from ``n_min`` up. O(n) calls.

    Returns
    -------
    keys : ndarray of int64
        Always within budget (checked). With ``"scan"`` their count is the smallest in
        ``n_min..n_max`` that meets the budget. With ``"bisect"`` the count is the smallest
        among the counts examined, and one key fewer was examined and fails (unless the count
        is ``n_min``); it is the smallest overall when the error never rises with the count
        (true of no interpolating selector in general: see the module docstring).

    Raises
    ------
    ValueError
        When even ``n_max`` keys exceed the budget, or on bad arguments.
    """
    if not n_min >= 2 or not n_max >= n_min:
        raise SettingsError(f"need 2 <= n_min <= n_max, got n_min={n_min}, n_max={n_max}")
    if not max_error >= 0:
        raise ValueError(f"max_error must be >= 0, got {max_error!r}")
    if search not in ("bisect", "scan"):
        raise ValueError(f"search must be 'bisect' or 'scan', got {search!r}")
    cache: dict[int, tuple[np.ndarray, float]] = {}

    def ok(n):
        if n not in cache:
            keys = np.asarray(select_by_count(n), dtype=np.int64)
            cache[n] = (keys, float(error_of_keys(keys)))
        return cache[n][1] <= max_error

    if search == "scan":
        for n in range(n_min, n_max + 1):
            if ok(n):
                return cache[n][0]
        raise SettingsError(f"even {n_max} keys exceed max_error={max_error}")
    lo, step, hi = None, 1, n_min  # lo: largest count known to fail below hi
    while not ok(hi):
        if hi == n_max:
            raise SettingsError(f"even {n_max} keys exceed max_error={max_error} (error {cache[n_max][1]:.6g})")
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
