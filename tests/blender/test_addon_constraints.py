"""The add-on's key constraints without Blender (``reduce.py``, ``played.py`` and ``constraints.py``
import no bpy): forced rows and the least spacing in each method, checked by brute force, and the
library's contacts and per-frame budgets as the add-on asks for them."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from keyposes.contacts import detect_contacts, runs
from keyposes.motion import Skeleton

from builders import addon_module

reduce, played, constraints = (addon_module(name) for name in ("reduce", "played", "constraints"))


def _sse(X, keys):
    t = np.arange(X.shape[0])
    seg = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    a = ((t - keys[seg]) / (keys[seg + 1] - keys[seg]))[:, None]
    return float(((X - (1 - a) * X[keys[seg]] - a * X[keys[seg + 1]]) ** 2).sum())


def _key_sets(n, k, forced, m):
    """Every key set of ``k`` rows holding ``forced`` (and the ends), gaps >= ``m``."""
    f = set(forced) | {0, n - 1}
    for inner in itertools.combinations(range(1, n - 1), k - 2):
        keys = np.array((0, *inner, n - 1))
        if f <= set(keys.tolist()) and np.diff(keys).min() >= m:
            yield keys


@pytest.mark.parametrize("forced, m", [((), 1), ((5,), 1), ((4, 9), 2), ((), 3), ((6,), 2)])
def test_optimal_is_exact_with_forced_rows_and_spacing(forced, m):
    rng = np.random.default_rng(3)
    X = np.cumsum(rng.normal(size=(14, 3)), axis=0)
    layers = reduce.OptimalLayers(X, forced=list(forced), min_spacing=m)
    for k in range(len(set(forced)) + 2, 7):
        sets = list(_key_sets(14, k, forced, m))
        if not sets:
            with pytest.raises(ValueError):
                layers.keys(k)
            continue
        keys = layers.keys(k)
        assert set(forced) <= set(keys.tolist()) and np.diff(keys).min() >= m and keys.size == k
        assert _sse(X, keys) == pytest.approx(min(_sse(X, s) for s in sets), rel=1e-9, abs=1e-9)


def test_greedy_and_uniform_hold_forced_rows_and_spacing():
    rng = np.random.default_rng(4)
    X = np.cumsum(rng.normal(size=(200, 3)), axis=0)
    forced = [17, 60, 61, 150]
    for k in (6, 12, 30):
        g = reduce.greedy_keys(X, k, forced=forced, min_spacing=1)
        assert g.size == k and set(forced) <= set(g.tolist())
        u = reduce.uniform_keys(200, k, forced=forced)
        assert u.size == k and set(forced) <= set(u.tolist()) and np.all(np.diff(u) > 0)
    g = reduce.greedy_keys(X, 30, forced=[17, 150], min_spacing=5)
    assert np.diff(g).min() >= 5 and {17, 150} <= set(g.tolist())
    # no forced rows: uniform is the library's formula
    np.testing.assert_array_equal(reduce.uniform_keys(343, 9), np.floor(np.arange(9) * 342 / 8 + 0.5))
    with pytest.raises(ValueError, match="cannot hold the 6 forced keys"):
        reduce.uniform_keys(200, 5, forced=forced)
    with pytest.raises(ValueError, match="at least 5 frames apart do not fit"):
        reduce.greedy_keys(X, 45, forced=[17, 150], min_spacing=5)
    assert reduce.most_keys(200, [17, 150], 5) == 1 + 17 // 5 + 133 // 5 + 49 // 5


def test_uniform_gaps_are_as_even_as_the_forced_rows_allow():
    """The longest gap of uniform's keys is the least any key set of that count holding the
    forced rows can have, up to the rounding to whole frames (brute force)."""
    n, forced = 15, (4,)
    for k in range(3, 8):
        u = reduce.uniform_keys(n, k, forced=forced)
        best = min(np.diff(s).max() for s in _key_sets(n, k, forced, 1))
        assert np.diff(u).max() <= best + 1


def test_repair_keeps_the_spacing():
    """A segment is within the budget when it spans at most 6 frames: the repair adds the
    fewest keys, never closer than the spacing."""

    def segment(a, b):
        return 0.0 if b - a <= 6 else 10.0

    keys = reduce.repair([0, 40], 1.0, segment, min_spacing=3)
    assert keys[0] == 0 and keys[-1] == 40 and np.diff(keys).max() <= 6 and np.diff(keys).min() >= 3
    assert keys.size == 1 + int(np.ceil(40 / 6))


def test_excess_is_the_budget_test():
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(2, 30, 4, 3))
    d = np.linalg.norm(b - a, axis=-1)
    assert played.excess(a, b, 2.0) == pytest.approx(d.max())
    allow = np.full(d.shape, 10.0)
    allow[5:9, 1] = 0.5
    within = bool(np.all(d <= allow))
    assert (played.excess(a, b, 10.0, allow) <= 10.0) == within
    assert played.excess(a, b, 10.0, allow) == pytest.approx((d / allow).max() * 10.0)


def test_forced_frame_messages():
    assert constraints.parse_frames(" 12, 40,12 ,") == [12, 40]
    with pytest.raises(ValueError, match="got 'x1'"):
        constraints.parse_frames("3, x1")
    np.testing.assert_array_equal(constraints.user_rows([12, 40], 10, 50), [2, 30])
    with pytest.raises(ValueError, match=r"forced frame 51 is outside the frames reduced \(10-50\)"):
        constraints.user_rows([51], 10, 50)
    with pytest.raises(ValueError, match="forced keys 14 and 16 are closer than the least spacing of 3"):
        constraints.check_spacing(np.array([0, 4, 6, 9]), 3, 10)


def _walker(n=240, fps=120.0):
    """A hip, one leg (knee, ankle, toe) in world cm, z up: the foot planted on frames 0-79 and
    160-239, swinging 30 cm forward and 10 cm up in between."""
    names = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"]
    parents = np.array([-1, 0, 1, 2, 3])
    t = np.arange(n)
    swing = np.clip((t - 80) / 80.0, 0.0, 1.0)
    lift = np.where((t > 80) & (t < 160), 10.0 * np.sin(np.pi * swing), 0.0)
    foot = np.stack([30.0 * swing, np.zeros(n), 8.0 + lift], axis=1)
    P = np.empty((n, 5, 3))
    P[:, 0] = foot * [0.5, 1, 0] + [0, 10, 95]
    P[:, 1] = P[:, 0] + [0, 10, -5]
    P[:, 2] = (P[:, 1] + foot) / 2 + [3, 0, 0]
    P[:, 3] = foot
    P[:, 4] = foot + [12, 0, -8]
    return P, names, parents, fps


def test_library_rules_contacts_and_foot_drift():
    P, names, parents, fps = _walker()
    rules = constraints.library_rules(
        P, names, parents, fps, 101, contact_keys=True, foot_drift_cm=0.5, forced_frames=[150], min_spacing=2
    )
    skeleton = Skeleton(
        names=tuple(names),
        parents=parents,
        offsets=np.zeros((5, 3)),
        channels=tuple(("Zrotation", "Yrotation", "Xrotation") for _ in names),
    )
    found = detect_contacts(P, names, skeleton, fps, up=2)
    assert found.in_contact[:70].all() and not found.in_contact[100:140].any()
    events = set(found.events().tolist())
    assert set(rules.forced.tolist()) == events | {0, 239, 150 - 101}
    assert rules.min_spacing == 2
    # the foot drift: 0.5 cm on exactly the contact frames of each foot joint, nothing elsewhere
    B = rules.frame_budgets
    for i, j in enumerate(found.joints):
        on = np.zeros(240, dtype=bool)
        for a, b in runs(found.in_contact[:, i]):
            on[a : b + 1] = True
        np.testing.assert_array_equal(np.isfinite(B[:, j]), on)
        assert np.all(B[on, j] == 0.5)
    assert np.isinf(B[:, [0, 1, 2]]).all()
    spans = rules.contacts["contacts"]
    assert set(spans) == {"LeftFoot", "LeftToeBase"}
    assert spans["LeftFoot"][0][0] == 101  # scene frames
    np.testing.assert_array_equal(rules.allowance(2.0, [3, 4]), np.minimum(B[:, [3, 4]], 2.0))
    plain = constraints.library_rules(P, names, parents, fps, 101)
    assert plain.frame_budgets is None and plain.contacts is None and plain.forced.tolist() == [0, 239]


def test_library_rules_hold_keys():
    """The walker stands still on frames 0-80 and 160-239: both ends of each hold are forced."""
    P, names, parents, fps = _walker()
    rules = constraints.library_rules(P, names, parents, fps, 1, hold_keys=True)
    assert rules.contacts["holds"] == [[1, 81], [161, 240]]  # scene frames
    assert rules.forced.tolist() == [0, 80, 160, 239] and rules.frame_budgets is None
