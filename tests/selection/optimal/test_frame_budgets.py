"""Per-frame budgets, a least spacing and forced keys in the position optimum: the fewest keys
under every budget at once, exactly (brute force over every key set of small clips)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from keyposes.features import make_clip
from keyposes.io import read
from keyposes.reconstruction import rebuilt_positions
from keyposes.selection.optimal.positions import fewest_keys


def _small(sample_bvh, n=11, step=12, offset=1):
    m = read(sample_bvh)
    return make_clip(m.replace(values=m.values[offset::step][:n].copy(), reference_frame=None))


def _errors(clip, keys):
    return np.linalg.norm(rebuilt_positions(clip, np.asarray(keys), mode="slerp") - clip.positions, axis=-1)


def _sets(n, forced=(), min_spacing=1):
    inner = [t for t in range(1, n - 1) if t not in forced]
    for r in range(len(inner) + 1):
        for extra in itertools.combinations(inner, r):
            keys = np.array(sorted({0, n - 1, *forced, *extra}))
            if np.diff(keys).min() >= min_spacing:
                yield keys


def _brute(clip, budgets, forced=(), min_spacing=1):
    """The fewest keys with every joint on every frame within ``budgets`` (n, J), cm."""
    best = None
    for keys in _sets(clip.n_frames, forced, min_spacing):
        if best is not None and len(keys) >= best:
            continue
        if (_errors(clip, keys) <= budgets + 1e-9).all():
            best = len(keys)
    return best


@pytest.mark.parametrize("offset", [1, 40, 150])
def test_frame_budgets_are_exact(sample_bvh, offset):
    clip = _small(sample_bvh, offset=offset)
    n, J = clip.n_frames, clip.positions.shape[1]
    feet = [j for j, name in enumerate(clip.joint_names) if "Foot" in name or "Toe" in name]
    worst = _errors(clip, [0, n - 1]).max()
    for E in (0.15 * worst, 0.4 * worst):
        for tight in (0.2, 0.5):
            F = np.full((n, J), np.inf)
            F[2:7, feet[:2]] = tight * E  # a planted left foot on frames 2-6
            F[8:10, feet[2:]] = 0.5 * tight * E
            B = np.minimum(F, E)
            res = fewest_keys(clip, E, frame_budgets=F)
            assert res.exact
            assert (_errors(clip, res.keys) <= B + 1e-9).all()
            assert res.n_keys == _brute(clip, B), (offset, E, tight)


def test_least_spacing_and_forced_keys_are_exact(sample_bvh):
    clip = _small(sample_bvh, n=12, offset=20)
    n, J = clip.n_frames, clip.positions.shape[1]
    worst = _errors(clip, [0, n - 1]).max()
    for E in (0.1 * worst, 0.3 * worst):
        B = np.full((n, J), E)
        for m in (2, 3):
            if _brute(clip, B, min_spacing=m) is None:
                with pytest.raises(ValueError, match="apart"):
                    fewest_keys(clip, E, min_spacing=m)
                continue
            res = fewest_keys(clip, E, min_spacing=m)
            assert np.diff(res.keys).min() >= m
            assert (_errors(clip, res.keys) <= B + 1e-9).all()
            assert res.n_keys == _brute(clip, B, min_spacing=m), (E, m)


def _inputs(clip):
    from keyposes.selection import inputs_for

    return inputs_for(clip, "optimal")


@pytest.mark.parametrize("objective", ["position_max", "position_sse"])
def test_the_door_keeps_the_position_optimum_exact_given_forced_keys(sample_bvh, objective):
    from keyposes.budget import Budget
    from keyposes.selection import Rules, select

    clip = _small(sample_bvh, n=11, offset=60)
    x = _inputs(clip)
    forced = (3, 4, 8)
    n = clip.n_frames
    for n_keys in range(len(forced) + 2, n + 1):
        keys = select(x, "optimal", Budget(n_keys=n_keys), rules=Rules(forced=np.array(forced)), objective=objective)
        assert len(keys) == n_keys and set(forced) <= set(keys.tolist())

        def cost(k):
            e = _errors(clip, k)
            return e.max() if objective == "position_max" else (e**2).sum()

        best = min(cost(k) for k in _sets(n, forced) if len(k) == n_keys)
        assert cost(keys) == pytest.approx(best, rel=1e-7, abs=1e-9), n_keys


def test_the_door_fewest_under_every_constraint_at_once(sample_bvh):
    from keyposes.budget import Budget
    from keyposes.selection import Rules, select

    clip = _small(sample_bvh, n=12, offset=90)
    x = _inputs(clip)
    n, J = clip.n_frames, clip.positions.shape[1]
    worst = _errors(clip, [0, n - 1]).max()
    feet = [j for j, name in enumerate(clip.joint_names) if "Foot" in name]
    forced = (5,)
    for E in (0.15 * worst, 0.35 * worst):
        F = np.full((n, J), np.inf)
        F[1:4, feet] = 0.3 * E
        B = np.minimum(F, E)
        for m in (1, 2):
            want = _brute(clip, B, forced=forced, min_spacing=m)
            rules = Rules(forced=np.array(forced), min_spacing=m, frame_budgets=F)
            if want is None:
                with pytest.raises(Exception, match="apart"):
                    select(x, "optimal", Budget(max_error=float(E)), rules=rules)
                continue
            keys = select(x, "optimal", Budget(max_error=float(E)), rules=rules)
            assert 5 in keys and np.diff(keys).min() >= m
            assert (_errors(clip, keys) <= B + 1e-9).all()
            assert len(keys) == want, (E, m)
