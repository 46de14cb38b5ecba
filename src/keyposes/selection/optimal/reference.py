"""The brute-force oracles the optimum is tested against: every key set tried, costs computed
directly. Tiny inputs only, and never on a user's path (the tests and benchmarks import this).

:func:`objective_value` is the channel objective of given keys from ``np.interp`` (no prefix
sums); :func:`brute_force_keys` the channel optimum by trying every key set;
:func:`brute_force` the position-space optimum the same way (costs from
:func:`~keyposes.selection.optimal.position_cost.keys_cost`, checked in turn against
``reconstruction.rebuilt_positions`` by the tests).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.clip import Clip
from keyposes.selection.optimal.channels import _as_matrix
from keyposes.selection.optimal.position_cost import PositionModel, keys_cost, position_model

__all__ = ["brute_force", "brute_force_keys", "objective_value"]


def objective_value(X, keys, *, objective: str = "sse", norm: str = "l2") -> float:
    """The objective of given keys, computed directly (no prefix sums), for checking.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
    keys : array_like of int, sorted, with the first and last frame
    """
    X = np.asarray(X, dtype=np.float64)
    keys = np.asarray(keys)
    t = np.arange(X.shape[0])
    rebuilt = np.column_stack([np.interp(t, keys, X[keys, c]) for c in range(X.shape[1])])
    err = X - rebuilt
    if objective == "sse":
        return float(np.sum(err * err))
    if norm == "linf":
        return float(np.max(np.abs(err)))
    return float(np.max(np.sqrt(np.sum(err * err, axis=1))))


def brute_force_keys(X, n_keys: int, *, objective: str = "sse", norm: str = "l2"):
    """Reference: try every key set (tiny inputs only). Returns (keys, objective value)."""
    X = _as_matrix(X)
    n = X.shape[0]
    n_keys = check_n_keys(n_keys, n)
    if math.comb(n - 2, n_keys - 2) > 200_000:
        raise ValueError("too many key sets for brute force")
    best, best_keys = np.inf, None
    for inner in itertools.combinations(range(1, n - 1), n_keys - 2):
        keys = np.array((0, *inner, n - 1))
        v = objective_value(X, keys, objective=objective, norm=norm)
        if v < best:
            best, best_keys = v, keys
    if best_keys is None:
        raise ValueError("no key set has a finite objective")
    return best_keys.astype(np.int64), best


def brute_force(clip: Clip | PositionModel, n_keys: int, *, objective: str = "max", weights=None):
    """Reference: try every key set of ``n_keys`` (tiny clips only). Returns (keys, cost)."""
    model = clip if isinstance(clip, PositionModel) else position_model(clip, weights)
    n = model.n_frames
    n_keys = check_n_keys(n_keys, n)
    if math.comb(n - 2, n_keys - 2) > 100_000:
        raise ValueError("too many key sets for brute force")
    best, best_keys = np.inf, None
    for inner in itertools.combinations(range(1, n - 1), n_keys - 2):
        keys = np.array((0, *inner, n - 1), dtype=np.int64)
        v = keys_cost(model, keys, objective=objective)
        if v < best:
            best, best_keys = v, keys
    return best_keys, best
