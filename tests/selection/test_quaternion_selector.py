"""Quaternion-distance selection (Shen, Sun & Pan 2004)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keyposes.clip import Clip
from keyposes.selection import quaternion

from builders import keys_by


def rotation_clip(rotvecs):
    """A clip whose joints' local rotations are the given rotation vectors (n, j, 3)."""
    rotvecs = np.asarray(rotvecs, dtype=np.float64)
    n, j, _ = rotvecs.shape
    q = Rotation.from_rotvec(rotvecs.reshape(-1, 3)).as_quat().reshape(n, j, 4)[..., [3, 0, 1, 2]]
    return Clip(
        channels=np.degrees(rotvecs.reshape(n, -1)),
        rotation_columns=np.ones(3 * j, bool),
        positions=np.zeros((n, j, 3)),
        quaternions=q,
        joint_names=tuple(f"j{i}" for i in range(j)),
        fps=30.0,
    )


def test_distance_is_the_rotation_angle():
    rv = np.zeros((3, 2, 3))
    rv[1, 0] = [0, 0, np.pi / 2]  # joint 0 turns 90 degrees
    rv[2, :] = [np.pi / 3, 0, 0]  # both joints turn 60 degrees
    clip = rotation_clip(rv)
    assert quaternion.frame_distance(clip, 0, 0) == 0.0
    assert quaternion.frame_distance(clip, 0, 1) == pytest.approx(np.pi / 2)
    assert quaternion.frame_distance(clip, 0, 2) == pytest.approx(2 * np.pi / 3)
    # q and -q are the same rotation
    flipped = Clip(**{**clip.__dict__, "quaternions": -clip.quaternions})
    assert quaternion.frame_distance(flipped, 0, 1) == pytest.approx(np.pi / 2)
    w = quaternion.joint_weights([-1, 0], falloff=0.25)
    np.testing.assert_allclose(w, [1.0, 0.25])
    assert quaternion.frame_distance(clip, 0, 2, weights="hierarchy", parents=[-1, 0], falloff=0.25) == pytest.approx(
        1.25 * np.pi / 3
    )


def test_picks_the_frame_where_a_rotation_changes_abruptly():
    n, jump = 90, 57
    rv = np.zeros((n, 3, 3))
    rv[:, 1, 0] = np.linspace(0.0, 0.05, n)  # slow drift of one joint
    rv[jump:, 2, 2] = 1.0  # a sudden 57-degree turn of another, held
    keys = keys_by("quaternion", rotation_clip(rv), 3)
    np.testing.assert_array_equal(keys, [0, jump, n - 1])


def test_threshold_walk_is_the_original_algorithm():
    rv = np.zeros((20, 1, 3))
    rv[:, 0, 0] = np.arange(20) * 0.1  # 0.1 rad per frame
    clip = rotation_clip(rv)
    # a key once the angle to the last key exceeds 0.25 rad: every third frame
    np.testing.assert_array_equal(quaternion.threshold_keys(clip, 0.25), [0, 3, 6, 9, 12, 15, 18, 19])


def test_exact_count_even_where_the_walk_skips_it():
    # identical steps make the count jump: every threshold gives 2 or n keys here
    rv = np.zeros((12, 1, 3))
    rv[::2, 0, 0] = 1.0
    clip = rotation_clip(rv)
    for n_keys in range(2, 13):
        keys = keys_by("quaternion", clip, n_keys)
        assert keys.shape == (n_keys,) and keys[0] == 0 and keys[-1] == 11
        assert np.all(np.diff(keys) > 0)


def test_marker_data_and_bad_weights_raise():
    clip = rotation_clip(np.zeros((5, 2, 3)))
    markers = Clip(**{**clip.__dict__, "quaternions": None})
    with pytest.raises(ValueError, match="marker data"):
        keys_by("quaternion", markers, 3)
    with pytest.raises(ValueError, match="parents"):
        keys_by("quaternion", clip, 3, weights="hierarchy")
    with pytest.raises(ValueError, match="weights"):
        keys_by("quaternion", clip, 3, weights=[1.0])
