"""Rebuilding from key frames: exactness at keys, linear signals, slerp, wrap-around."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from keyposes.features import make_clip
from keyposes.kinematics import joint_positions, local_quaternions
from keyposes.motion import Motion, Skeleton
from keyposes.reconstruction import interpolate, rebuilt_positions, reconstruct, slerp_interpolate
from keyposes.rotations import euler_to_quat, quat_angle, slerp

ROT = ("Zrotation", "Yrotation", "Xrotation")
POS = ("Xposition", "Yposition", "Zposition")


def motion(values, *, cm_per_unit=1.0):
    # the child has two rotation channels and a channel-less tip, so its rotation shows in FK
    sk = Skeleton(
        ("root", "child", "tip"),
        np.array([-1, 0, 1]),
        [[0, 0, 0], [0, 2, 0], [1, 0, 1]],
        [POS + ROT, ("Zrotation", "Xrotation"), ()],
    )
    return Motion(values=np.asarray(values, dtype=float), frame_time=0.01, skeleton=sk, cm_per_unit=cm_per_unit)


def random_motion(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return motion(np.cumsum(rng.normal(0, 5, (n, 8)), axis=0))


def test_interpolate_all_keys_is_identity_and_keys_are_exact():
    X = np.random.default_rng(1).normal(size=(25, 3, 2))
    np.testing.assert_array_equal(interpolate(X, np.arange(25)), X)
    keys = np.array([0, 4, 5, 17, 24])
    out = interpolate(X, keys)
    assert out.shape == X.shape
    np.testing.assert_array_equal(out[keys], X[keys])


def test_interpolate_matches_np_interp():
    X = np.random.default_rng(2).normal(size=(30, 4))
    keys = np.array([0, 3, 11, 12, 29])
    out = interpolate(X, keys)
    for c in range(4):
        np.testing.assert_allclose(out[:, c], np.interp(np.arange(30), keys, X[keys, c]))


def test_linear_signal_is_rebuilt_from_its_ends():
    t = np.arange(50.0)
    X = np.stack([3 * t - 7, -0.5 * t], axis=1)
    np.testing.assert_allclose(interpolate(X, [0, 49]), X, atol=1e-12)


@pytest.mark.parametrize("keys", [[1, 9], [0, 5], [0, 5, 5, 9], [0, 7, 3, 9], [0.5, 9]])
def test_bad_keys_are_rejected(keys):
    with pytest.raises(ValueError):
        interpolate(np.zeros((10, 2)), keys)


@pytest.mark.parametrize("mode", ["linear", "slerp"])
def test_all_frames_as_keys_rebuild_exactly(mode):
    m = random_motion()
    r = reconstruct(m, np.arange(m.n_frames), mode=mode)
    np.testing.assert_array_equal(r.values, m.values)
    clip = make_clip(m)
    np.testing.assert_array_equal(rebuilt_positions(clip, np.arange(clip.n_frames), mode=mode), clip.positions)


@pytest.mark.parametrize("mode", ["linear", "slerp"])
def test_key_frames_are_exact_and_input_untouched(mode):
    m = random_motion()
    before = m.values.copy()
    keys = np.array([0, 10, 11, 30, 39])
    r = reconstruct(m, keys, mode=mode)
    np.testing.assert_array_equal(r.values[keys], m.values[keys])
    np.testing.assert_array_equal(m.values, before)
    assert r.skeleton is m.skeleton and r.frame_time == m.frame_time
    clip = make_clip(m)
    np.testing.assert_array_equal(rebuilt_positions(clip, keys, mode=mode)[keys], clip.positions[keys])


def test_linear_goes_the_short_way_round_and_keeps_the_file_range():
    v = np.zeros((4, 8))
    v[:, 3] = [170, 179, -179, -170]
    r = reconstruct(motion(v), [0, 3], mode="linear")
    np.testing.assert_allclose(r.values[:, 3], [170, 170 + 20 / 3, -170 - 20 / 3, -170])


def test_slerp_midpoint_of_two_known_rotations():
    v = np.zeros((3, 8))
    v[2, 3:6] = [90, 0, 90]  # root: Rz(90) Rx(90), a 120-degree turn about (1, 1, 1)
    v[2, 6:8] = [40, -30]
    v[:, 0] = [0, 5, 20]  # the root moves; the position channel is lerped
    m = motion(v)
    r = reconstruct(m, [0, 2], mode="slerp")
    q = local_quaternions(r)
    q0, q2 = local_quaternions(m)[[0, 2]]
    np.testing.assert_allclose(quat_angle(q[1, 0], q0[0]), np.radians(60), atol=1e-9)
    np.testing.assert_allclose(quat_angle(q[1, 0], q2[0]), np.radians(60), atol=1e-9)
    mid = slerp(q0, q2, 0.5)
    assert quat_angle(q[1, 0], mid[0]) < 1e-9
    # the child has only Z and X channels: it gets the slerped rotation as those can hold it,
    # which here is close to, but not exactly, the slerp
    assert 1e-4 < quat_angle(q[1, 1], mid[1]) < np.radians(5)
    assert r.values[1, 0] == pytest.approx(10)
    # the linear rebuild of the same channels is a different (wrong-axis) rotation
    lin = local_quaternions(reconstruct(m, [0, 2], mode="linear"))
    assert quat_angle(lin[1, 0], q[1, 0]) > 0.05


def test_slerp_interpolate_of_one_axis_equals_linear_angle():
    angles = np.linspace(0, 150, 11)[:, None]
    q = euler_to_quat(angles, "Y")
    rebuilt = slerp_interpolate(q, [0, 10])
    assert quat_angle(rebuilt, q).max() < 1e-7


@pytest.mark.parametrize("mode", ["linear", "slerp"])
def test_rebuilt_positions_are_the_fk_of_the_rebuilt_motion(mode):
    m = random_motion(seed=3).replace(cm_per_unit=2.0)
    keys = np.array([0, 7, 20, 39])
    clip = make_clip(m)
    expected = joint_positions(reconstruct(m, keys, mode=mode)) * 2.0
    np.testing.assert_allclose(rebuilt_positions(clip, keys, mode=mode), expected, atol=1e-9)


def test_marker_positions_are_lerped():
    vals = np.random.default_rng(4).normal(size=(12, 6))
    m = Motion(values=vals, frame_time=0.01, markers=("a", "b"), format="c3d", cm_per_unit=0.1)
    clip = make_clip(m)
    keys = [0, 5, 11]
    np.testing.assert_allclose(rebuilt_positions(clip, keys, mode="slerp"), interpolate(clip.positions, keys))
    np.testing.assert_allclose(reconstruct(m, keys).values, interpolate(vals, keys))


def test_cmu_rebuild(shared_data):
    from keyposes.io import read

    m = read(shared_data / "cmu/02_01.bvh")
    clip = make_clip(m)
    n = clip.n_frames
    keys = np.unique(np.round(np.linspace(0, n - 1, 20)).astype(int))
    lin = rebuilt_positions(clip, keys, mode="linear")
    slp = rebuilt_positions(clip, keys, mode="slerp")
    err_lin = np.linalg.norm(lin - clip.positions, axis=-1)
    err_slp = np.linalg.norm(slp - clip.positions, axis=-1)
    assert err_lin[keys].max() == 0 and err_slp[keys].max() == 0
    # a walk from 20 keys: mean error a few cm, never metres
    assert 0.1 < err_slp.mean() < 10 and err_slp.max() < 60
    assert 0.1 < err_lin.mean() < 10
    # the Motion rebuilt by slerp, re-read as Euler channels, poses the same skeleton
    sub = m.frames(clip.start, clip.start + n)
    r = reconstruct(sub, keys, mode="slerp")
    np.testing.assert_allclose(joint_positions(r) * m.cm_per_unit, slp, atol=1e-6)
    # and its rotation values stay in the file's range
    rot = m.skeleton.rotation_columns()
    assert np.abs(r.values[:, rot]).max() <= np.abs(sub.values[:, rot]).max() + 1


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 40),
    inner=st.sets(st.integers(1, 38), max_size=10),
    seed=st.integers(0, 2**16),
)
def test_interpolate_stays_between_the_keys_around_each_row(n, inner, seed):
    X = np.random.default_rng(seed).normal(size=(n, 3))
    keys = np.array(sorted({0, n - 1} | {k for k in inner if k < n - 1}))
    out = interpolate(X, keys)
    np.testing.assert_array_equal(out[keys], X[keys])
    for a, b in zip(keys[:-1], keys[1:], strict=False):
        lo = np.minimum(X[a], X[b]) - 1e-12
        hi = np.maximum(X[a], X[b]) + 1e-12
        assert np.all((out[a : b + 1] >= lo) & (out[a : b + 1] <= hi))
