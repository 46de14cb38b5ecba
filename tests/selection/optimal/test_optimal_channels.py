"""The channel-space optimum: equal to brute force, never beaten under its own objective."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.selection.optimal.channels import fewest_keys_max, optimal_path
from keyposes.selection.optimal.reference import brute_force_keys, objective_value

from builders import keys_by

CASES = [("sse", "l2"), ("max", "l2"), ("max", "linf")]


def random_walks(seed, n_cases=12):
    rng = np.random.default_rng(seed)
    for _ in range(n_cases):
        n = int(rng.integers(3, 11))
        d = int(rng.integers(1, 4))
        yield np.cumsum(rng.normal(size=(n, d)), axis=0)


@pytest.mark.parametrize("objective,norm", CASES)
@pytest.mark.parametrize("seed", [0, 1])
def test_equals_brute_force_for_every_count(objective, norm, seed):
    for X in random_walks(seed):
        n = X.shape[0]
        # band=1 and table_bytes=0 force every long segment through the bound and the
        # bisection path; the defaults take the table path
        for kwargs in ({}, {"band": 1, "table_bytes": 0}, {"band": 2}):
            path = optimal_path(X, max_keys=n, objective=objective, norm=norm, **kwargs)
            assert path.exact
            for k in range(2, n + 1):
                _, best = brute_force_keys(X, k, objective=objective, norm=norm)
                keys = path.keys(k)
                assert keys.shape == (k,) and keys[0] == 0 and keys[-1] == n - 1
                got = objective_value(X, keys, objective=objective, norm=norm)
                assert got == pytest.approx(best, rel=1e-9, abs=1e-9)
                assert path.errors[k] == pytest.approx(best, rel=1e-7, abs=1e-9)


def test_bound_path_on_a_longer_clip_matches_the_table_path(sample_clip):
    X = sample_clip.channels[:200]
    with_table = optimal_path(X, max_keys=20)
    without = optimal_path(X, max_keys=20, band=4, table_bytes=0)
    np.testing.assert_allclose(without.errors[2:], with_table.errors[2:], rtol=1e-9)
    for k in (2, 5, 20):
        assert objective_value(X, without.keys(k)) == pytest.approx(with_table.errors[k], rel=1e-9)


def test_error_need_not_fall_with_the_count():
    # why budgets search counts: a third key makes the best squared error worse
    X = np.array([[0.0], [1.0], [-1.0], [0.0]])
    path = optimal_path(X, max_keys=4)
    assert path.errors[2] == pytest.approx(2.0)
    assert path.errors[3] == pytest.approx(2.25)
    assert path.errors[4] == 0.0


def test_max_segment_binds_and_is_flagged():
    X = np.cumsum(np.random.default_rng(3).normal(size=(40, 2)), axis=0)
    for objective in ("sse", "max"):
        path = optimal_path(X, max_keys=10, objective=objective, max_segment=6)
        assert not path.exact
        keys = path.keys(10)
        assert np.max(np.diff(keys)) <= 6
        assert path.errors[10] >= optimal_path(X, max_keys=10, objective=objective).errors[10] - 1e-9
    with pytest.raises(ValueError, match="too short"):
        optimal_path(X, max_keys=3, max_segment=5)
    with pytest.raises(ValueError, match="no 3 keys"):
        optimal_path(X, max_keys=10, max_segment=6).keys(3)


def test_fewest_keys_under_a_max_error_is_the_brute_force_minimum():
    for X in random_walks(7, n_cases=8):
        n = X.shape[0]
        for norm in ("l2", "linf"):
            worst = [brute_force_keys(X, k, objective="max", norm=norm)[1] for k in range(2, n + 1)]
            for budget in (0.0, 0.5, 1.0, 3.0):
                keys = fewest_keys_max(X, budget, norm=norm)
                assert objective_value(X, keys, objective="max", norm=norm) <= budget + 1e-12
                expected = 2 + next(i for i, w in enumerate(worst) if w <= budget + 1e-12)
                assert keys.shape[0] == expected


def test_bad_arguments():
    X = np.zeros((5, 2))
    with pytest.raises(ValueError, match="objective"):
        optimal_path(X, max_keys=3, objective="mae")
    with pytest.raises(ValueError, match="max_keys"):
        optimal_path(X, max_keys=6)
    with pytest.raises(ValueError, match="NaN"):
        optimal_path(np.full((5, 2), np.nan), max_keys=3)
    with pytest.raises(ValueError, match="max_segment"):
        optimal_path(X, max_keys=3, max_segment=0)


@pytest.mark.parametrize("n_keys", [5, 16, 34, 60])
def test_never_worse_than_the_other_selectors(sample_clip, n_keys):
    X = sample_clip.channels
    assert X.shape[0] == 343
    best = objective_value(X, keys_by("optimal", sample_clip, n_keys))
    for method in ("uniform", "greedy", "saliency", "quaternion"):
        other = objective_value(X, keys_by(method, sample_clip, n_keys))
        assert best <= other * (1 + 1e-9), method
    # and the "max" objective is never beaten on the worst frame either
    worst = objective_value(X, keys_by("optimal", sample_clip, n_keys, objective="max"), objective="max")
    greedy_worst = objective_value(X, keys_by("greedy", sample_clip, n_keys), objective="max")
    assert worst <= greedy_worst * (1 + 1e-9)


def test_selector_takes_a_feature_matrix(sample_clip):
    X = sample_clip.feature_matrix("positions")
    keys = keys_by("optimal", sample_clip, 12, features="positions")
    np.testing.assert_array_equal(keys, optimal_path(X, max_keys=12).keys(12))
    assert objective_value(X, keys) <= objective_value(X, keys_by("greedy", sample_clip, 12, features="positions"))


@pytest.mark.slow
def test_every_count_to_ten_percent_on_a_long_clip(shared_data):
    from keyposes import features, io
    from keyposes.selection import greedy
    from keyposes.selection.uniform import uniform_keys

    X = features.make_clip(io.read(shared_data / "cmu" / "13_29.bvh")).channels
    n = X.shape[0]
    max_keys = round(0.1 * n)
    path = optimal_path(X, max_keys=max_keys)
    assert path.exact and path.errors.shape == (max_keys + 1,)
    for k in (2, 3, 30, round(0.04 * n), max_keys):
        keys = path.keys(k)
        assert keys.shape == (k,) and np.all(np.diff(keys) > 0)
        direct = objective_value(X, keys)
        assert direct == pytest.approx(path.errors[k], rel=1e-7)
        assert direct <= objective_value(X, greedy.greedy_keys(X, k)) * (1 + 1e-9)
        assert direct <= objective_value(X, uniform_keys(n, k)) * (1 + 1e-9)


def test_cap_certificate_is_sound_and_found_when_long_segments_cost_more():
    rng = np.random.default_rng(5)
    X = np.cumsum(rng.normal(size=(60, 2)), axis=0)
    full = optimal_path(X, max_keys=30)
    for cap in (4, 8, 59):
        capped = optimal_path(X, max_keys=30, max_segment=cap)
        assert capped.exact_counts[2:].sum() > 0 or cap < 59
        for k in range(2, 31):
            if capped.exact_counts[k]:  # a certified count is the true optimum
                assert capped.errors[k] == pytest.approx(full.errors[k], rel=1e-9, abs=1e-9)
    # a steep zig-zag: every segment longer than 2 frames has a large residual, so the cap is certified
    Z = np.array([[0.0], [10.0]] * 20)
    z = optimal_path(Z, max_keys=40, max_segment=2)
    assert z.exact_counts[40] and z.errors[40] == 0.0
