"""The position-space optimum: brute force on small clips, an independent rebuild, and the
property that it never needs more keys than uniform, on every clip of the developer set."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import shared_bvh_files
from scipy.spatial.transform import Rotation, Slerp

from keyposes.features import make_clip
from keyposes.io import read
from keyposes.motion import Motion
from keyposes.reconstruction import rebuilt_positions
from keyposes.selection import uniform
from keyposes.selection.optimal import position_cost
from keyposes.selection.optimal import positions as position_optimal
from keyposes.selection.optimal.joint_groups import budget_weights, joint_groups

from builders import chain_motion, sample_cut

# ---------------------------------------------------------------------------------------
# An independent rebuild: scipy rotations and slerp, forward kinematics written out here


def _layout(skeleton):
    start = 0
    out = []
    for chans in skeleton.channels:
        rot = [(start + i, c[0]) for i, c in enumerate(chans) if c.endswith("rotation")]
        pos = {c[0]: start + i for i, c in enumerate(chans) if c.endswith("position")}
        out.append((rot, pos))
        start += len(chans)
    return out


def independent_positions(motion: Motion, keys=None) -> np.ndarray:
    """World joint positions (cm) of ``motion``, or of it rebuilt from ``keys`` by slerp of each
    joint's rotation and linear interpolation of translations (what an engine plays)."""
    sk = motion.skeleton
    v = motion.values
    n = v.shape[0]
    t = np.arange(n)
    mats, trans = [], []
    for j, (rot, pos) in enumerate(_layout(sk)):
        if rot:
            r = Rotation.from_euler("".join(a for _, a in rot), v[:, [c for c, _ in rot]], degrees=True)
        else:
            r = Rotation.identity(n)
        tr = np.tile(np.asarray(sk.offsets[j], dtype=float), (n, 1))
        for axis, col in pos.items():
            tr[:, "XYZ".index(axis)] = v[:, col]
        if keys is not None:
            r = Slerp(keys, r[keys])(t)
            tr = np.column_stack([np.interp(t, keys, tr[keys, c]) for c in range(3)])
        mats.append(r.as_matrix())
        trans.append(tr)
    world_m, world_p = [], []
    for j, p in enumerate(sk.parents):
        if p < 0:
            world_m.append(mats[j])
            world_p.append(trans[j])
        else:
            world_m.append(world_m[p] @ mats[j])
            world_p.append(world_p[p] + np.einsum("fab,fb->fa", world_m[p], trans[j]))
    return np.stack(world_p, axis=1) * motion.cm_per_unit


def independent_errors(motion, keys):
    """Per frame and joint distance (cm) between the original and the rebuild from ``keys``."""
    return np.linalg.norm(independent_positions(motion, keys) - independent_positions(motion), axis=-1)


# ---------------------------------------------------------------------------------------
# Small clips


def all_key_sets(n):
    for r in range(0, n - 1):
        for inner in itertools.combinations(range(1, n - 1), r):
            yield np.array((0, *inner, n - 1))


def small_cases(sample_bvh):
    yield "walk", sample_cut(sample_bvh)
    for seed in (0, 1, 2):
        yield f"synthetic{seed}", chain_motion(seed, 9)


def test_kernel_matches_the_library_rebuild_and_an_independent_one(sample_bvh):
    m = read(sample_bvh)
    clip = make_clip(m)
    model = position_cost.position_model(clip)
    keys = uniform.uniform_keys(clip.n_frames, 15)
    lib = np.linalg.norm(rebuilt_positions(clip, keys) - clip.positions, axis=-1)
    ind = independent_errors(m.frames(1, m.n_frames), keys)
    np.testing.assert_allclose(lib, ind, atol=1e-8)
    assert position_cost.keys_cost(model, keys) == pytest.approx(ind.max(), abs=1e-8)
    assert position_cost.keys_cost(model, keys, objective="sse") == pytest.approx((ind**2).sum(), rel=1e-9)
    # early exit: only known to exceed the stop
    assert position_cost.keys_cost(model, keys, stop=1.0) > 1.0


@pytest.mark.parametrize("weighted", [False, True])
def test_every_objective_and_budget_equals_brute_force(sample_bvh, weighted):
    for name, motion in small_cases(sample_bvh):
        clip = make_clip(motion)
        n = clip.n_frames
        J = motion.skeleton.n_joints
        rng = np.random.default_rng(len(name))
        w = np.ones(J)
        if weighted:
            w = rng.uniform(0.2, 2.0, J)
            w[rng.choice(np.arange(1, J), size=max(1, J // 3), replace=False)] = 0.0  # left out
        sets = list(all_key_sets(n))
        errs = [independent_errors(motion, k) * w for k in sets]
        worst = np.array([e.max() for e in errs])
        total = np.array([(e**2).sum() for e in errs])
        sizes = np.array([len(k) for k in sets])
        model = position_cost.position_model(clip, w)
        # the kernel agrees with the independent rebuild on every key set; ties below are
        # decided on the kernel's own numbers (the two differ by rounding, ~1e-14 cm)
        kernel_worst = np.array([position_cost.keys_cost(model, k) for k in sets])
        np.testing.assert_allclose(kernel_worst, worst, rtol=1e-9, atol=1e-9)
        # every count: minimax and total squared error
        for objective, value in (("max", worst), ("sse", total)):
            path = position_optimal.position_path(model, max_keys=n, objective=objective)
            assert path.exact
            for k in range(2, n + 1):
                best = value[sizes == k].min()
                assert path.errors[k] == pytest.approx(best, rel=1e-7, abs=1e-7), (name, objective, k)
                got = path.keys(k)
                assert got.shape == (k,)
                assert value[[np.array_equal(s, got) for s in sets].index(True)] == pytest.approx(best, abs=1e-7)
            # a cap on segment length: the counts it certifies are the true optimum
            capped = position_optimal.position_path(model, max_keys=n, objective=objective, max_segment=3)
            for k in np.nonzero(capped.exact_counts)[0]:
                assert capped.errors[k] == pytest.approx(value[sizes == k].min(), rel=1e-7, abs=1e-7)
        # fewest keys for budgets across the range of errors, including exact ties
        for E in [*np.quantile(worst, [0.02, 0.1, 0.3, 0.6, 0.95]), *np.sort(kernel_worst)[[0, 3, 20]]]:
            res = position_optimal.fewest_keys(model, float(E))
            assert res.exact
            assert res.n_keys == sizes[kernel_worst <= E].min(), (name, E)
            assert (independent_errors(motion, res.keys) * w).max() <= E + 1e-9
            assert res.error == pytest.approx((independent_errors(motion, res.keys) * w).max(), abs=1e-8)
        assert res.counted_joints == tuple(motion.skeleton.names[j] for j in range(J) if w[j] > 0)


def test_bad_arguments():
    clip = make_clip(chain_motion(0, 9))
    with pytest.raises(ValueError, match="max_error"):
        position_optimal.fewest_keys(clip, -1.0)
    with pytest.raises(ValueError, match="weights"):
        position_cost.position_model(clip, weights=[1, 2])
    with pytest.raises(ValueError, match="every weight is 0"):
        position_cost.position_model(clip, weights=np.zeros(4))
    with pytest.raises(ValueError, match="objective"):
        position_optimal.position_path(clip, max_keys=4, objective="mean")


# ---------------------------------------------------------------------------------------
# Body parts


def test_groups_partition_a_cmu_skeleton(sample_bvh):
    sk = read(sample_bvh).skeleton
    g = joint_groups(sk)
    assert sorted(sum(g.values(), ())) == list(range(sk.n_joints))
    names = {k: {sk.names[j] for j in v} for k, v in g.items()}
    assert names["hands"] == {"LeftHand", "RightHand"}
    assert {"LThumb", "RThumb", "LeftHandIndex1", "LeftFingerBase"} <= names["fingers"]
    assert names["feet"] == {"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"}
    assert {"LeftUpLeg", "LeftLeg", "LHipJoint"} <= names["legs"]
    assert {"LeftShoulder", "LeftArm", "LeftForeArm"} <= names["arms"]
    assert {"Hips", "Spine", "Head", "Neck"} <= names["spine_head"]


def test_group_budgets_become_weights_and_left_out_joints_do_not_count(sample_bvh):
    m = read(sample_bvh)
    b = budget_weights(m.skeleton, 1.0, groups={"end_effectors": 3.0, "fingers": None})
    names = m.skeleton.names
    assert b.budgets[names.index("LeftHand")] == 3.0 and b.budgets[names.index("Head")] == 3.0
    assert b.budgets[names.index("Spine")] == 1.0
    assert not np.isfinite(b.budgets[names.index("LThumb")]) and b.weights[names.index("LThumb")] == 0
    assert "LThumb" not in b.counted_joints and "LThumb" in b.record(names)["joints_left_out"]
    clip = make_clip(m.frames(0, 120))
    res = position_optimal.fewest_keys(position_cost.position_model(clip, b.weights), 1.0)
    err = np.linalg.norm(rebuilt_positions(clip, res.keys) - clip.positions, axis=-1)
    assert np.all(err <= b.budgets + 1e-9)  # every counted joint within its own budget
    plain = position_optimal.fewest_keys(clip, 1.0)
    assert res.n_keys <= plain.n_keys  # looser budgets never need more keys
    with pytest.raises(ValueError, match="unknown joint group"):
        budget_weights(m.skeleton, 1.0, groups={"tails": 2})
    b2 = budget_weights(m.skeleton, 2.0, exclude=("fingers", "Head"))
    assert not np.isfinite(b2.budgets[names.index("Head")])


# ---------------------------------------------------------------------------------------
# Every clip of the developer set


def uniform_fewest(model, n, E):
    for k in range(2, n + 1):
        if position_cost.keys_cost(model, uniform.uniform_keys(n, k), stop=E) <= E:
            return k
    raise AssertionError("adjacent keys always meet a budget")


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_never_more_keys_than_uniform(shared_data, path):
    clip = make_clip(read(path))
    model = position_cost.position_model(clip)
    for E in (1.0, 2.0, 5.0):
        res = position_optimal.fewest_keys(model, E)
        assert res.n_keys <= uniform_fewest(model, clip.n_frames, E)
        err = np.linalg.norm(rebuilt_positions(clip, res.keys) - clip.positions, axis=-1).max()
        assert err <= E + 1e-9 and err == pytest.approx(res.error, abs=1e-8)


def test_translations_from_positions_equal_those_from_the_channels(sample_bvh):
    from keyposes.kinematics import local_translations

    for motion in (chain_motion(3, 30), read(sample_bvh)):
        clip = make_clip(motion)
        carrier = Motion(values=clip.channels, frame_time=1.0, skeleton=motion.skeleton)
        want = local_translations(carrier) * motion.cm_per_unit
        got = position_cost.local_translations_cm(motion.skeleton, clip.positions, clip.quaternions)
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_registry_adapters(sample_bvh):
    from types import SimpleNamespace

    clip = make_clip(read(sample_bvh).frames(0, 90))
    x = SimpleNamespace(skeleton=clip.skeleton, positions=clip.positions, quaternions=clip.quaternions)
    assert position_optimal.fewest(x, 2.0, "position_p99_cm") is None  # not exact for that measure
    keys = position_optimal.fewest(x, 2.0, "position_max_cm")
    np.testing.assert_array_equal(keys, position_optimal.fewest_keys(clip, 2.0).keys)
    loose = position_optimal.fewest(x, 2.0, "position_max_cm", groups={"end_effectors": 6.0}, exclude=("fingers",))
    assert len(loose) <= len(keys)
    per_count = position_optimal.by_count(x, 8)
    path = position_optimal.position_path(clip, max_keys=8)
    for k in (2, 5, 8):
        np.testing.assert_array_equal(per_count(k), path.keys(k))
    np.testing.assert_array_equal(position_optimal.by_count(x, 6)(6), path.keys(6))
    with pytest.raises(ValueError, match="max_segment"):
        position_optimal.check_options({"max_segment": 0})


def test_fewest_keys_under_a_cap_meet_the_budget_and_say_whether_exact(sample_bvh):
    clip = make_clip(sample_cut(sample_bvh, n=40, step=3))
    model = position_cost.position_model(clip)
    n = clip.n_frames
    for budget in (0.5, 2.0, 6.0):
        free = position_optimal.fewest_keys(model, budget)
        assert free.exact
        for cap in (2, 5, 12, n):
            capped = position_optimal.fewest_keys(model, budget, max_segment=cap)
            assert capped.error <= budget * (1 + 1e-9) and np.max(np.diff(capped.keys)) <= cap
            assert capped.n_keys >= free.n_keys  # an upper bound on the fewest
            if capped.exact:
                assert capped.n_keys == free.n_keys
        assert position_optimal.fewest_keys(model, budget, max_segment=n).exact
