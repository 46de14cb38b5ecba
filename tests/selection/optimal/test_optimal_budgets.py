"""The optimum's exact error budgets on the channels: the fewest keys within a largest channel
error (minimax) or a total squared error, checked against the direct objective and every
smaller count."""

from __future__ import annotations

import numpy as np

from keyposes.selection.optimal import channels
from keyposes.selection.optimal.reference import objective_value


def test_exact_budgets_for_the_optimal_selector(sample_clip):
    X = sample_clip.channels[:120]
    keys = channels.fewest_keys_max(X, 5.0, norm="linf")  # degrees / file units, any channel, any frame
    assert objective_value(X, keys, objective="max", norm="linf") <= 5.0
    fewer = channels.fewest_keys_max(X, 10.0, norm="linf")
    assert fewer.shape[0] < keys.shape[0]
    path = channels.optimal_path(X, max_keys=keys.shape[0], objective="max", norm="linf")
    assert path.errors[keys.shape[0] - 1] > 5.0  # the optimum with one key fewer misses it
    assert np.all(path.errors[2 : keys.shape[0]] > 5.0)  # and so does every smaller count
    sse_path = channels.optimal_path(X, max_keys=30)
    limit = sse_path.errors[12] * 1.0000001
    keys = channels.fewest_keys_sse(X, limit, n_max=30)
    assert objective_value(X, keys) <= limit * (1 + 1e-9)
    assert np.all(sse_path.errors[2 : keys.shape[0]] > limit)
