"""Error budgets: the fewest keys whose rebuild error stays within a limit, by the generic count
search of :mod:`keyposes.selection.fewest` (the optimum's exact budgets: tests/selection/optimal)."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.selection import fewest, greedy
from keyposes.selection.optimal.reference import brute_force_keys, objective_value

from builders import reference_rebuild


@pytest.fixture(scope="module")
def channels(sample_clip):
    return sample_clip.channels


def mae(X, keys):
    """The paper's error: mean absolute channel error of the linear rebuild."""
    return float(np.mean(np.abs(X - reference_rebuild(X, keys))))


@pytest.mark.parametrize("search", ["bisect", "scan"])
def test_keys_meet_the_budget_and_a_looser_budget_needs_fewer(channels, search):
    n = channels.shape[0]
    counts = []
    for limit in (0.5, 1.0, 3.0):
        keys = fewest.fewest_keys(
            lambda k: greedy.greedy_keys(channels, k), lambda k: mae(channels, k), limit, n_max=n, search=search
        )
        assert mae(channels, keys) <= limit
        assert keys[0] == 0 and keys[-1] == n - 1
        # one key fewer fails (bisect: it was examined; scan: every smaller count failed)
        assert mae(channels, greedy.greedy_keys(channels, keys.shape[0] - 1)) > limit
        counts.append(keys.shape[0])
    assert counts[0] > counts[1] > counts[2]


def test_scan_finds_the_first_count_even_when_the_error_is_not_monotone():
    X = np.array([[0.0], [1.0], [-1.0], [0.0], [0.0]])
    errors = {k: brute_force_keys(X, k)[1] for k in range(2, 6)}

    def select(k):
        return brute_force_keys(X, k)[0]

    def error(keys):
        return objective_value(X, keys)

    limit = errors[2]
    keys = fewest.fewest_keys(select, error, limit, n_max=5, search="scan")
    assert keys.shape[0] == 2


def test_unreachable_budget_and_bad_arguments(channels):

    def select(k):
        return greedy.greedy_keys(channels, k)

    with pytest.raises(ValueError, match="exceed"):
        fewest.fewest_keys(select, lambda k: mae(channels, k), 1e-6, n_max=10)
    with pytest.raises(ValueError, match="n_min"):
        fewest.fewest_keys(select, lambda k: 0.0, 1.0, n_min=5, n_max=3)
    with pytest.raises(ValueError, match="search"):
        fewest.fewest_keys(select, lambda k: 0.0, 1.0, n_max=3, search="linear")
