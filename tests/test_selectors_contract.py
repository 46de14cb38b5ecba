"""Every registered selector keeps the keys contract (sorted, unique, ends, exact count)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keyposes.clip import Clip
from keyposes.selection import SELECTORS, n_keys_for_rate, select

N_FRAMES = 80
# curves runs an embedding: PCA keeps it fast and deterministic here
OPTIONS = {"curves": {"embedding": "pca"}}


def synthetic_clip(n_frames=N_FRAMES, n_joints=5, seed=0):
    """A smooth random motion: rotation vectors and root path from filtered noise."""
    rng = np.random.default_rng(seed)
    kernel = np.hanning(15)
    kernel /= kernel.sum()

    def smooth_noise(*shape):
        x = np.cumsum(rng.normal(size=(n_frames, *shape)), axis=0)
        return np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, x)

    rotvec = 0.2 * smooth_noise(n_joints, 3)
    root = 3.0 * smooth_noise(3)
    q = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(n_frames, n_joints, 4)[..., [3, 0, 1, 2]]
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)  # small rotations: w > 0 is sign-continuous
    degrees = np.degrees(rotvec.reshape(n_frames, -1))
    channels = np.concatenate([root, degrees], axis=1)
    rotation_columns = np.r_[np.zeros(3, bool), np.ones(3 * n_joints, bool)]
    offsets = np.array([0.0, 10.0, 0.0])
    positions = root[:, None, :] + np.cumsum(np.broadcast_to(offsets, (n_joints, 3)), axis=0)[None] \
        + 2.0 * smooth_noise(n_joints, 3)
    return Clip(channels=channels, rotation_columns=rotation_columns, positions=positions,
                quaternions=q, joint_names=tuple(f"j{i}" for i in range(n_joints)), fps=30.0)


@pytest.fixture(scope="module")
def clip():
    return synthetic_clip()


@pytest.mark.parametrize("method", sorted(SELECTORS))
@pytest.mark.parametrize("n_keys", [2, 3, 9, 40, N_FRAMES])
def test_keys_contract(clip, method, n_keys):
    before = {name: np.array(getattr(clip, name)) for name in ("channels", "positions", "quaternions")}
    keys = SELECTORS[method](clip, n_keys=n_keys, **OPTIONS.get(method, {}))
    assert isinstance(keys, np.ndarray) and keys.dtype == np.int64
    assert keys.shape == (n_keys,)
    assert keys[0] == 0 and keys[-1] == N_FRAMES - 1
    assert np.all(np.diff(keys) > 0)  # sorted and unique
    again = SELECTORS[method](clip, n_keys=n_keys, **OPTIONS.get(method, {}))
    np.testing.assert_array_equal(keys, again)  # deterministic
    for name, value in before.items():  # inputs untouched
        np.testing.assert_array_equal(getattr(clip, name), value)


@pytest.mark.parametrize("method", sorted(SELECTORS))
@pytest.mark.parametrize("bad", [0, 1, N_FRAMES + 1, 2.5, "3"])
def test_count_out_of_range_is_a_value_error(clip, method, bad):
    with pytest.raises(ValueError):
        SELECTORS[method](clip, n_keys=bad, **OPTIONS.get(method, {}))


def test_select_by_rate_and_validation(clip):
    assert n_keys_for_rate(0.05, 80) == 4
    assert n_keys_for_rate(0.001, 80) == 2  # clamped
    assert select(clip, "uniform", key_rate=0.1).shape == (8,)
    np.testing.assert_array_equal(select(clip, "greedy", n_keys=5), SELECTORS["greedy"](clip, n_keys=5))
    with pytest.raises(ValueError, match="unknown selection method"):
        select(clip, "nope", n_keys=3)
    with pytest.raises(ValueError, match="not both"):
        select(clip, "uniform", n_keys=3, key_rate=0.1)
    with pytest.raises(ValueError, match="needs n_keys"):
        select(clip, "uniform")
    with pytest.raises(ValueError, match="key_rate"):
        select(clip, "uniform", key_rate=1.5)


def test_uniform_is_the_rounded_formula():
    from keyposes.selection.uniform import uniform_keys

    for n, k in [(10, 4), (343, 16), (7, 7), (1000, 2), (101, 11)]:
        keys = uniform_keys(n, k)
        expected = np.floor(np.arange(k) * (n - 1) / (k - 1) + 0.5)
        np.testing.assert_array_equal(keys, expected)
        assert np.all(np.diff(keys) > 0)
    np.testing.assert_array_equal(uniform_keys(101, 11), np.arange(0, 101, 10))


def test_registry_has_no_side_effects():
    from keyposes import selection

    assert set(selection.SELECTORS) == {"curves", "uniform", "saliency", "quaternion", "greedy", "optimal"}
