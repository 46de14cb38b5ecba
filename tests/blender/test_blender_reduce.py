"""The add-on's NumPy selectors give the library's keys (no Blender needed)."""

from __future__ import annotations

import numpy as np
import pytest

import keyposes
from keyposes.exporters._pose import key_poses
from keyposes.features import make_clip
from keyposes.selection.greedy import greedy_keys
from keyposes.selection.optimal.channels import optimal_path
from keyposes.selection.uniform import uniform_keys

from builders import addon_module

reduce, played = addon_module("reduce"), addon_module("played")


@pytest.fixture(scope="module")
def clip(sample_bvh):
    return make_clip(keyposes.read(sample_bvh))


def test_optimal_equals_the_library(clip):
    X = clip.feature_matrix("positions")
    np.testing.assert_allclose(reduce.positions_features(clip.positions), X)
    layers = reduce.OptimalLayers(X)
    path = optimal_path(X, max_keys=30)
    for k in (2, 3, 7, 15, 30):
        np.testing.assert_array_equal(layers.keys(k), path.keys(k))
        assert layers.sse(k) == pytest.approx(path.errors[k], rel=1e-9)


def test_optimal_with_a_segment_limit_covers_and_is_no_better(clip):
    X = clip.feature_matrix("positions")
    full, short = reduce.OptimalLayers(X), reduce.OptimalLayers(X, max_segment=20)
    keys = short.keys(25)
    assert np.diff(keys).max() <= 20
    assert short.sse(25) >= full.sse(25) - 1e-6
    with pytest.raises(ValueError, match="cannot cover"):
        short.keys(3)


def test_greedy_and_uniform_equal_the_library(clip):
    X = clip.feature_matrix("positions")
    for k in (2, 9, 40):
        np.testing.assert_array_equal(reduce.greedy_keys(X, k), greedy_keys(X, k))
        np.testing.assert_array_equal(reduce.uniform_keys(len(X), k), uniform_keys(len(X), k))


def test_rebuild_is_keyposes_slerp_rebuild(sample_bvh):
    from keyposes.reconstruction import rebuilt_positions

    motion = keyposes.read(sample_bvh)
    clip = make_clip(motion)
    keys = np.array([0, 30, 75, 150, clip.n_frames - 1])
    kp = key_poses(motion, np.arange(1, motion.n_frames))
    # the library's local rotations and translations as bone channels with identity rest rotations
    rest = np.tile(np.eye(4), (len(kp.names), 1, 1))
    q = played.slerp_rebuild(kp.frame_rotations, keys, "rotation")
    t = played.slerp_rebuild(kp.frame_translations, keys, "linear")
    ours = played.forward_kinematics(rest, kp.parents, q, t) * 100.0
    np.testing.assert_allclose(ours, rebuilt_positions(clip, keys, mode="slerp"), atol=1e-6)


def test_fewest_keys_bisects_like_the_library():
    from keyposes.selection.fewest import fewest_keys

    errors = {2: 9.0, 3: 5.0, 4: 1.5, 5: 0.5, 6: 2.0, 7: 0.1}

    def select(n):
        return np.arange(n)

    def error(keys):
        return errors.get(len(keys), 0.0)

    for budget in (0.2, 1.0, 3.0, 6.0):
        ours = reduce.fewest_keys(select, error, budget, n_max=10)
        np.testing.assert_array_equal(ours, fewest_keys(select, error, budget, n_max=10))
    with pytest.raises(ValueError, match="even 3 keys"):
        reduce.fewest_keys(select, error, 0.01, n_max=3)
