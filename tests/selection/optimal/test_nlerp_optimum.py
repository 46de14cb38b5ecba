"""The exact cm optimum under the nlerp rebuild (what Blender plays): brute force on small clips
against an independent nlerp rebuild written out here, for every count and budget."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from keyposes.features import make_clip
from keyposes.io import read
from keyposes.kinematics import local_quaternions, local_translations
from keyposes.motion import Motion
from keyposes.reconstruction import rebuilt_positions
from keyposes.rotations import quat_to_matrix
from keyposes.selection.optimal.position_cost import keys_cost, position_model
from keyposes.selection.optimal.positions import fewest_keys, position_path

from builders import chain_motion, sample_cut


def independent_nlerp_positions(motion: Motion, keys=None) -> np.ndarray:
    """World joint positions (cm); with ``keys``, each joint's quaternion keys blended component by
    component on the short arc and normalised, translations lerped, forward kinematics written out."""
    q = local_quaternions(motion)
    T = local_translations(motion)
    n = q.shape[0]
    if keys is not None:
        keys = np.asarray(keys)
        t = np.arange(n)
        s = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
        i, j = keys[s], keys[s + 1]
        a = ((t - i) / (j - i))[:, None, None]
        qj = q[j] * np.where(np.sum(q[i] * q[j], axis=-1, keepdims=True) < 0, -1.0, 1.0)
        b = (1 - a) * q[i] + a * qj
        q = b / np.linalg.norm(b, axis=-1, keepdims=True)
        T = (1 - a) * T[i] + a * T[j]
    M = quat_to_matrix(q)
    W = np.empty_like(M)
    P = np.empty_like(T)
    for k, p in enumerate(motion.skeleton.parents):
        if p < 0:
            W[:, k], P[:, k] = M[:, k], T[:, k]
        else:
            W[:, k] = W[:, p] @ M[:, k]
            P[:, k] = P[:, p] + np.einsum("fab,fb->fa", W[:, p], T[:, k])
    return P * motion.cm_per_unit


def errors(motion, keys):
    return np.linalg.norm(independent_nlerp_positions(motion, keys) - independent_nlerp_positions(motion), axis=-1)


def all_key_sets(n):
    for r in range(0, n - 1):
        for inner in itertools.combinations(range(1, n - 1), r):
            yield np.array((0, *inner, n - 1))


def test_nlerp_kernel_equals_the_library_and_an_independent_rebuild(sample_bvh):
    m = read(sample_bvh)
    clip = make_clip(m)
    keys = np.unique(np.r_[0 : clip.n_frames : 23, clip.n_frames - 1])
    lib = np.linalg.norm(rebuilt_positions(clip, keys, mode="nlerp") - clip.positions, axis=-1)
    ind = errors(m.frames(1, m.n_frames), keys)
    np.testing.assert_allclose(lib, ind, atol=1e-8)

    assert keys_cost(position_model(clip, rebuild="nlerp"), keys) == pytest.approx(ind.max(), abs=1e-8)
    assert abs(keys_cost(position_model(clip), keys) - ind.max()) > 1e-4  # slerp plays something else


@pytest.mark.parametrize("case", ["walk", "chain0", "chain1", "chain2"])
def test_nlerp_fewest_and_every_count_equal_brute_force(sample_bvh, case):
    motion = sample_cut(sample_bvh) if case == "walk" else chain_motion(int(case[-1]), 9, turn_deg=40, limb_deg=45)
    clip = make_clip(motion)
    n = clip.n_frames
    sets = list(all_key_sets(n))
    errs = [errors(motion, k) for k in sets]
    worst = np.array([e.max() for e in errs])
    total = np.array([(e**2).sum() for e in errs])
    sizes = np.array([len(k) for k in sets])
    model = position_model(clip, rebuild="nlerp")

    kernel = np.array([keys_cost(model, k) for k in sets])
    np.testing.assert_allclose(kernel, worst, rtol=1e-9, atol=1e-9)
    for objective, value in (("max", worst), ("sse", total)):
        path = position_path(model, max_keys=n, objective=objective)
        for k in range(2, n + 1):
            assert path.errors[k] == pytest.approx(value[sizes == k].min(), rel=1e-7, abs=1e-7), (case, objective, k)
    for E in [*np.quantile(worst, [0.02, 0.1, 0.3, 0.6, 0.95]), *np.sort(kernel)[[0, 3, 20]]]:
        res = fewest_keys(model, float(E))
        assert res.exact and res.n_keys == sizes[kernel <= E].min(), (case, E)
        assert errors(motion, res.keys).max() <= E + 1e-9
