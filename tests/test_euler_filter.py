"""The Euler filter: same rotations, no gimbal flips, and channel-space selectors blind to flips."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.features import make_clip, unwrapped_channels
from keyposes.io import read
from keyposes.metrics import channel_errors
from keyposes.reconstruction import interpolate, rebuilt_positions
from keyposes.rotations import euler_alternative, euler_filter, euler_to_quat, make_continuous
from keyposes.selection import greedy

from builders import keys_by

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]


def same_rotation(a, b, order):
    qa, qb = euler_to_quat(a, order), euler_to_quat(b, order)
    return np.abs(np.abs(np.sum(qa * qb, axis=-1)) - 1.0).max() < 1e-12


@pytest.mark.parametrize("order", ORDERS)
def test_the_alternative_triple_is_the_same_rotation(order):
    a = np.random.default_rng(0).uniform(-400, 400, (200, 3))
    assert same_rotation(a, euler_alternative(a), order)


@pytest.mark.parametrize("order", ORDERS)
def test_filter_keeps_rotations_and_removes_flips(order):
    rng = np.random.default_rng(1)
    smooth = np.cumsum(rng.normal(0, 2, (300, 4, 3)), axis=0)  # degrees, small steps
    noisy = smooth.copy()
    flip = rng.random((300, 4)) < 0.2
    flip[0] = False
    noisy[flip] = euler_alternative(noisy[flip])
    noisy[1:] += 360.0 * rng.integers(-2, 3, noisy[1:].shape)  # frame 0 is kept as it is
    out = euler_filter(noisy)
    assert same_rotation(out, noisy, order)
    np.testing.assert_allclose(out, smooth, atol=1e-9)
    np.testing.assert_array_equal(out[0], noisy[0])


def test_filter_rejects_bad_shapes():
    with pytest.raises(ValueError, match="n_frames"):
        euler_filter(np.zeros((5, 2)))


def inject_flips(motion, seed=0, share=0.15):
    """Every 3-rotation joint: some frames written as the other triple, plus whole turns."""
    rng = np.random.default_rng(seed)
    sk = motion.skeleton
    v = motion.values.copy()
    starts = sk.channel_offsets()
    for j in range(sk.n_joints):
        cols = [starts[j] + i for i, c in enumerate(sk.channels[j]) if c.endswith("rotation")]
        if len(cols) != 3:
            continue
        rows = np.nonzero(rng.random(motion.n_frames) < share)[0]
        rows = rows[rows > 1]  # frame 0 is the T-pose, dropped; frame 1 is the clip's first
        v[np.ix_(rows, cols)] = euler_alternative(v[np.ix_(rows, cols)])
        v[np.ix_(rows, cols)] += 360.0 * rng.integers(-1, 2, (rows.size, 3))
    return motion.replace(values=v)


def test_channel_selectors_do_not_see_injected_flips(sample_bvh):
    clean = read(sample_bvh)
    flipped = inject_flips(clean)
    a, b = make_clip(clean), make_clip(flipped)
    # the flips are real changes of the file's numbers, but no change of pose
    assert np.abs(flipped.values - clean.values).max() > 100
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-9)
    np.testing.assert_allclose(b.channels, a.channels, atol=1e-9)
    n = 14
    for select in (
        lambda c: keys_by("greedy", c, n),
        lambda c: keys_by("optimal", c, n),
        lambda c: keys_by("optimal", c, n, objective="max", norm="linf"),
        lambda c: keys_by("uniform", c, n),
    ):
        ka, kb = select(a), select(b)
        np.testing.assert_array_equal(ka, kb)
        ea = channel_errors(a.channels, interpolate(a.channels, ka), a.rotation_columns)
        eb = channel_errors(b.channels, interpolate(b.channels, kb), b.rotation_columns)
        assert ea["mae"] == pytest.approx(eb["mae"], rel=1e-9) and ea["max_abs"] == pytest.approx(eb["max_abs"])
        np.testing.assert_allclose(
            rebuilt_positions(b, kb, mode="linear"), rebuilt_positions(a, ka, mode="linear"), atol=1e-6
        )
    # without the filter the same flips do fool the channel-space selectors
    raw = unwrapped_channels(flipped.frames(1, flipped.n_frames), euler_filter_angles=False)
    assert not np.array_equal(greedy.greedy_keys(raw, n), keys_by("greedy", a, n))


def test_filter_leaves_every_frame_rotation_unchanged_on_real_data(sample_bvh):
    m = read(sample_bvh)
    clip = make_clip(m)
    from keyposes.kinematics import local_quaternions

    q_file = make_continuous(local_quaternions(m.frames(1, m.n_frames)))
    q_filtered = local_quaternions(m.frames(1, m.n_frames).replace(values=clip.channels))
    assert np.abs(np.abs(np.sum(q_file * q_filtered, axis=-1)) - 1).max() < 1e-12
