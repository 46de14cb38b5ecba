"""Forced keys: the exact optima stay exact given them (brute force over every key set that
holds the forced keys), and every other selector holds them with the count asked for."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from keyposes.errors import SettingsError
from keyposes.selection import forced as fk
from keyposes.selection.optimal.channels import fewest_keys_max, optimal_path
from keyposes.selection.optimal.reference import objective_value


def _brute(X, n_keys, forced, objective, norm="l2"):
    n = X.shape[0]
    inner = [t for t in range(1, n - 1) if t not in set(forced)]
    need = n_keys - len(forced)
    best = np.inf
    for extra in itertools.combinations(inner, need):
        keys = np.array(sorted({*forced, *extra}))
        best = min(best, objective_value(X, keys, objective=objective, norm=norm))
    return best


def _channel_path(X, objective, norm="l2"):
    def path_of(a, b, max_keys):
        p = optimal_path(X[a : b + 1], max_keys=max_keys, objective=objective, norm=norm)
        return p.errors, p.keys

    return path_of


@pytest.mark.parametrize("objective", ["sse", "max"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_channel_optimum_given_forced_keys_is_exact(objective, seed):
    rng = np.random.default_rng(seed)
    X = np.cumsum(rng.normal(size=(11, 2)), axis=0)
    forced = fk.forced_rows([3, 4, 7], 11)
    for n_keys in range(len(forced), 12):
        keys, value = fk.optimum_by_sections(_channel_path(X, objective), forced, n_keys, summed=objective == "sse")
        assert len(keys) == n_keys and set(forced) <= set(keys.tolist())
        assert value == pytest.approx(objective_value(X, keys, objective=objective), rel=1e-9, abs=1e-12)
        assert value == pytest.approx(_brute(X, n_keys, forced, objective), rel=1e-9, abs=1e-12)


def test_fewest_within_a_bound_given_forced_keys_is_exact():
    rng = np.random.default_rng(5)
    X = np.cumsum(rng.normal(size=(12, 3)), axis=0)
    forced = fk.forced_rows([2, 9], 12)
    for E in (0.3, 1.0, 2.5, 6.0):
        keys = fk.fewest_by_sections(lambda a, b, E=E: fewest_keys_max(X[a : b + 1], E, norm="linf"), forced)
        assert set(forced) <= set(keys.tolist())
        assert objective_value(X, keys, objective="max", norm="linf") <= E + 1e-12
        fewest = next(k for k in range(len(forced), 13) if _brute(X, k, forced, "max", "linf") <= E + 1e-12)
        assert len(keys) == fewest


def test_impossible_count_is_a_settings_error():
    forced = fk.forced_rows([10, 20, 30, 40, 50, 60], 100)  # 8 with both ends
    with pytest.raises(SettingsError, match="5 keys cannot hold the 8 forced keys"):
        fk.merge_forced(lambda k: np.linspace(0, 99, k).round().astype(np.int64), 5, forced)
    with pytest.raises(SettingsError, match="outside the 100 frames"):
        fk.forced_rows([100], 100)


def test_merge_keeps_the_count_and_the_forced_keys():
    def uniform(k):
        return np.floor(np.arange(k) * 99 / (k - 1) + 0.5).astype(np.int64)

    forced = fk.forced_rows([13, 14, 57], 100)
    for k in range(5, 40):
        keys = fk.merge_forced(uniform, k, forced)
        assert len(keys) == k and set(forced) <= set(keys.tolist()) and np.all(np.diff(keys) > 0)
    # with no forced key but the ends, the selector's own keys come back unchanged
    assert fk.merge_forced(uniform, 9, fk.forced_rows([], 100)).tolist() == uniform(9).tolist()


def test_fill_gaps_splits_the_longest_gap_first():
    assert fk.fill_gaps([0, 2, 10], 4).tolist() == [0, 2, 6, 10]
    assert fk.fill_gaps([0, 4, 8], 4).tolist() == [0, 2, 4, 8]  # a tie: the earliest gap
    with pytest.raises(SettingsError):
        fk.fill_gaps([0, 1, 2], 4)
    assert fk.fill_gaps([0, 10], 3, min_spacing=5).tolist() == [0, 5, 10]
    with pytest.raises(SettingsError, match="at least 6 frames apart"):
        fk.fill_gaps([0, 10], 3, min_spacing=6)


def test_least_spacing_by_merging():
    def uniform(k):
        return np.floor(np.arange(k) * 99 / (k - 1) + 0.5).astype(np.int64)

    forced = fk.forced_rows([40, 47], 100)
    assert fk.space_keys([0, 3, 10, 12, 38, 40, 47, 50, 99], forced, 5).tolist() == [0, 10, 40, 47, 99]
    for k in range(5, 16):
        keys = fk.merge_forced(uniform, k, forced, min_spacing=6)
        assert len(keys) == k and set(forced) <= set(keys.tolist()) and np.diff(keys).min() >= 6
    with pytest.raises(SettingsError):
        fk.merge_forced(uniform, 30, forced, min_spacing=6)
