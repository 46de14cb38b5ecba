"""The rebuilds per target (slerp, nlerp, euler): what each blends, and the nlerp angle bound."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from keyposes.features import make_clip
from keyposes.kinematics import forward_kinematics, joint_positions, local_quaternions, local_translations
from keyposes.motion import Motion, Skeleton
from keyposes.reconstruction import MODES, rebuilt_positions, reconstruct, slerp_interpolate
from keyposes.rotations import nlerp, slerp

ROT = ("Zrotation", "Xrotation", "Yrotation")
POS = ("Xposition", "Yposition", "Zposition")


def three_joint_motion(n=30, seed=0):
    sk = Skeleton(
        ("hips", "leg", "foot"), np.array([-1, 0, 1]), [[0, 0, 0], [0, -9, 1], [0, -8, 2]], [POS + ROT, ROT, ROT]
    )
    rng = np.random.default_rng(seed)
    return Motion(values=np.cumsum(rng.normal(0, 12, (n, 12)), axis=0), frame_time=1 / 120, skeleton=sk)


def turned(q0, q1):
    """Rotation angle between unit quaternions (radians), without arccos' rounding near 1."""
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    return 4 * np.arctan2(np.linalg.norm(q0 - q1, axis=-1), np.linalg.norm(q0 + q1, axis=-1))


def unit(rng, shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_nlerp_is_the_normalised_component_blend_on_the_short_arc():
    rng = np.random.default_rng(1)
    q0, q1 = unit(rng, (50,)), unit(rng, (50,))
    a = rng.uniform(size=50)
    s = np.where(np.sum(q0 * q1, axis=-1) < 0, -1.0, 1.0)[:, None]
    blend = (1 - a)[:, None] * q0 + a[:, None] * s * q1
    np.testing.assert_allclose(nlerp(q0, q1, a), blend / np.linalg.norm(blend, axis=-1, keepdims=True), atol=1e-15)
    # the same great circle as slerp, reached at another time: angle from q0 is atan2(a sin h, 1 - a + a cos h)
    h = np.arccos(np.abs(np.sum(q0 * q1, axis=-1)))
    psi = np.arctan2(a * np.sin(h), 1 - a + a * np.cos(h))
    np.testing.assert_allclose(nlerp(q0, q1, a), slerp(q0, q1, psi / np.where(h > 0, h, 1)), atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(theta=st.floats(0.0, np.pi), a=st.floats(0.0, 1.0), seed=st.integers(0, 2**16))
def test_nlerp_turns_at_most_a_times_4_tan_theta_over_4(theta, a, seed):
    # docs/selectors.md, the nlerp bound: angle(q_i, nlerp(q_i, q_j, a)) <= a 4 tan(theta / 4), theta = angle(q_i, q_j)
    rng = np.random.default_rng(seed)
    q0 = unit(rng, ())
    axis = rng.normal(size=3)
    turn = Rotation.from_rotvec(theta * axis / np.linalg.norm(axis)).as_quat(scalar_first=True)
    q1 = Rotation.from_quat(turn, scalar_first=True) * Rotation.from_quat(q0, scalar_first=True)
    q1 = q1.as_quat(scalar_first=True)
    moved = turned(q0, nlerp(q0, q1, a))
    assert moved <= a * 4 * np.tan(theta / 4) * (1 + 1e-9) + 1e-12
    # and slerp's a * theta is not a bound for nlerp past the middle (the reason a new bound is needed)
    if theta > 0.5 and 0.6 < a < 0.9:
        assert moved > a * theta


def test_the_nlerp_bound_is_tight_at_the_middle_of_a_half_turn():
    # the largest speed, 4 tan(theta / 4) per unit of a, is reached at a = 1/2
    q0 = np.array([1.0, 0, 0, 0])
    q1 = Rotation.from_rotvec([0, 0, np.pi * (1 - 1e-9)]).as_quat(scalar_first=True)
    da = 1e-6
    speed = (turned(q0, nlerp(q0, q1, 0.5 + da)) - turned(q0, nlerp(q0, q1, 0.5 - da))) / (2 * da)
    assert speed == pytest.approx(4 * np.tan(np.pi / 4), rel=1e-5)


@pytest.mark.parametrize("mode", MODES)
def test_rebuilt_positions_are_the_fk_of_the_rebuilt_motion_in_every_mode(mode):
    m = three_joint_motion(seed=2)
    keys = np.array([0, 6, 17, 29])
    clip = make_clip(m)
    want = joint_positions(reconstruct(m, keys, mode=mode))
    np.testing.assert_allclose(rebuilt_positions(clip, keys, mode=mode), want, atol=1e-9)


def test_nlerp_rebuild_is_an_independent_component_blend_of_the_keys():
    m = three_joint_motion(seed=3)
    keys = np.array([0, 11, 29])
    clip = make_clip(m)
    q = local_quaternions(m)
    T = local_translations(m)
    bq, bt = np.empty_like(q), np.empty_like(T)
    for t in range(m.n_frames):
        s = np.searchsorted(keys, t, side="right") - 1
        s = min(s, len(keys) - 2)
        i, j = keys[s], keys[s + 1]
        a = (t - i) / (j - i)
        qj = np.where(np.sum(q[i] * q[j], axis=-1, keepdims=True) < 0, -q[j], q[j])
        b = (1 - a) * q[i] + a * qj
        bq[t] = b / np.linalg.norm(b, axis=-1, keepdims=True)
        bt[t] = (1 - a) * T[i] + a * T[j]
    expected = forward_kinematics(bq, bt, m.skeleton.parents)
    np.testing.assert_allclose(rebuilt_positions(clip, keys, mode="nlerp"), expected, atol=1e-9)
    # and it differs from slerp between keys (the gap Blender shows), not at them
    gap = np.linalg.norm(rebuilt_positions(clip, keys, mode="slerp") - expected, axis=-1)
    assert gap[keys].max() < 1e-12 and gap.max() > 1e-3


def test_euler_is_the_linear_rebuild():
    m = three_joint_motion(seed=4)
    keys = [0, 9, 29]
    np.testing.assert_array_equal(reconstruct(m, keys, mode="euler").values, reconstruct(m, keys, mode="linear").values)
    clip = make_clip(m)
    euler = rebuilt_positions(clip, keys, mode="euler")
    np.testing.assert_array_equal(euler, rebuilt_positions(clip, keys, mode="linear"))


def test_slerp_interpolate_refuses_an_euler_blend():
    with pytest.raises(ValueError, match="rotation blend"):
        slerp_interpolate(np.tile([1.0, 0, 0, 0], (3, 1)), [0, 2], mode="euler")
