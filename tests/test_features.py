"""make_clip and unwrapped channels: frames used, unwrapping on those frames, units, markers."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.features import fill_gaps, frames_used, make_clip, unwrapped_channels
from keyposes.kinematics import joint_positions, local_quaternions
from keyposes.motion import Motion, Skeleton
from keyposes.rotations import quat_angle

ROT = ("Zrotation", "Yrotation", "Xrotation")
POS = ("Xposition", "Yposition", "Zposition")


def small_motion(values, *, reference_frame=None, cm_per_unit=1.0):
    sk = Skeleton(("root", "child"), np.array([-1, 0]), [[0, 0, 0], [0, 2, 0]], [POS + ROT, ROT])
    return Motion(
        values=np.asarray(values, dtype=float),
        frame_time=0.01,
        skeleton=sk,
        reference_frame=reference_frame,
        cm_per_unit=cm_per_unit,
    )


def rows(zrot_root, n=None):
    z = np.asarray(zrot_root, dtype=float)
    v = np.zeros((len(z), 9))
    v[:, 0] = np.arange(len(z))  # root x moves 1 unit a frame
    v[:, 3] = z
    return v


def test_unwrapped_channels_unwrap_rotations_only():
    v = rows([170, 179, -179, -170])
    v[:, 1] = [170, 179, -179, -170]  # a position column with the same numbers is not unwrapped
    m = small_motion(v)
    u = unwrapped_channels(m)
    np.testing.assert_allclose(u[:, 3], [170, 179, 181, 190])
    np.testing.assert_array_equal(u[:, 1], v[:, 1])
    np.testing.assert_array_equal(m.values, v)  # input untouched


def test_reference_frame_is_dropped_and_does_not_shift_the_unwrap():
    # converters write angles beyond 180 (CMU roots reach 202); after a T-pose of 0, a first
    # real frame of 190 would unwrap to -170 if the T-pose took part
    v = rows([0, 190, 195, 200])
    m = small_motion(v, reference_frame=0)
    clip = make_clip(m)
    assert clip.start == 1 and clip.n_frames == 3
    np.testing.assert_allclose(clip.channels[:, 3], [190, 195, 200])
    np.testing.assert_allclose(clip.positions[:, 0, 0], [1, 2, 3])
    kept = make_clip(m, keep_reference_frame=True)
    assert kept.start == 0 and kept.n_frames == 4
    np.testing.assert_allclose(kept.channels[:, 3], [0, -170, -165, -160])
    # the reference frame is dropped only when it is the first frame
    assert make_clip(small_motion(v, reference_frame=2)).n_frames == 4


def test_start_stop_narrow_the_frames():
    m = small_motion(rows(np.zeros(10)), reference_frame=0)
    clip = make_clip(m, start=3, stop=7)
    assert clip.start == 3 and clip.n_frames == 4
    np.testing.assert_array_equal(clip.channels[:, 0], [3, 4, 5, 6])
    assert frames_used(m, start=0) == (1, 10)  # narrowing never brings the reference back
    assert frames_used(m, stop=-2) == (1, 8)
    with pytest.raises(ValueError):
        make_clip(m, start=5, stop=5)


def test_clip_arrays_and_units():
    rng = np.random.default_rng(0)
    v = rng.uniform(-170, 170, (30, 9))
    m = small_motion(v, cm_per_unit=2.5)
    clip = make_clip(m)
    assert clip.positions.shape == (30, 2, 3)
    np.testing.assert_allclose(clip.positions, joint_positions(m) * 2.5)
    assert clip.joint_names == ("root", "child")
    np.testing.assert_array_equal(clip.rotation_columns, [False] * 3 + [True] * 6)
    assert clip.fps == pytest.approx(100)
    q = clip.quaternions
    assert q.shape == (30, 2, 4)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) >= 0)  # sign-continuous
    assert np.max(quat_angle(q, local_quaternions(m))) < 1e-6  # same rotations
    assert clip.skeleton is m.skeleton and clip.cm_per_unit == 2.5


def test_fill_gaps():
    x = np.array([[np.nan, 1.0], [2.0, np.nan], [np.nan, np.nan], [8.0, 4.0], [np.nan, np.nan]])
    out = fill_gaps(x)
    np.testing.assert_allclose(out[:, 0], [2, 2, 5, 8, 8])
    np.testing.assert_allclose(out[:, 1], [1, 2, 3, 4, 4])
    assert np.isnan(x).sum() == 6


def test_marker_clip_is_gap_filled():
    vals = np.arange(5 * 6, dtype=float).reshape(5, 6)
    vals[1:3, 0:3] = np.nan
    m = Motion(values=vals, frame_time=0.01, markers=("a", "b"), format="c3d", cm_per_unit=0.1)
    clip = make_clip(m)
    assert clip.quaternions is None and clip.joint_names == ("a", "b")
    assert not np.isnan(clip.channels).any()
    np.testing.assert_allclose(clip.channels[:, 0], [0, 6, 12, 18, 24])
    np.testing.assert_allclose(clip.positions, clip.channels.reshape(5, 2, 3) * 0.1)
    assert not clip.rotation_columns.any()


def test_cmu_clip(shared_data):
    from keyposes.io import read

    m = read(shared_data / "cmu/02_01.bvh")
    clip = make_clip(m)
    if m.reference_frame == 0:
        assert clip.start == 1 and clip.n_frames == m.n_frames - 1
    assert clip.channels.shape == (clip.n_frames, 96)
    # unwrapped: no rotation column jumps by more than 180 degrees between frames
    assert np.abs(np.diff(clip.channels[:, clip.rotation_columns], axis=0)).max() < 180
    # CMU units: the hips stand about a metre high (Y up)
    assert 70 < np.median(clip.positions[:, 0, 1]) < 120
