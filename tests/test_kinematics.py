"""Forward kinematics: hand-worked skeletons, scipy composition, constant bones on real clips."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keyposes.kinematics import (
    bone_lengths,
    end_site_positions,
    forward_kinematics,
    joint_positions,
    local_quaternions,
    local_translations,
    rest_positions,
)
from keyposes.motion import Motion, Skeleton

ROT = ("Zrotation", "Yrotation", "Xrotation")
POS = ("Xposition", "Yposition", "Zposition")


def chain(values, *, offsets, channels, end=None):
    n = len(offsets)
    sk = Skeleton(
        names=tuple(f"j{i}" for i in range(n)),
        parents=np.arange(n) - 1,
        offsets=np.asarray(offsets, dtype=float),
        channels=channels,
        end_sites=() if end is None else ((n - 1, np.asarray(end, dtype=float)),),
    )
    return Motion(values=np.atleast_2d(values), frame_time=0.01, skeleton=sk)


def test_two_joint_chain_rotated_90_about_z():
    # root at (1, 2, 3) turned 90 degrees about Z; the child 2 units along x lands 2 units along y
    m = chain(
        [[1, 2, 3, 90, 0, 0, 0, 0, 0]],
        offsets=[[0, 0, 0], [2, 0, 0]],
        channels=[POS + ROT, ROT],
        end=[0, 1, 0],
    )
    p = joint_positions(m)
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 4, 3]], atol=1e-12)
    # the end site hangs 1 along the child's y, which now points along -x
    np.testing.assert_allclose(end_site_positions(m)[0], [[0, 4, 3]], atol=1e-12)


def test_rotations_compose_down_the_chain():
    # three joints bent 90 degrees about Z each: a square corner walk
    m = chain(
        [[0, 0, 0, 90, 0, 0, 90, 0, 0, 0, 0, 0]],
        offsets=[[0, 0, 0], [1, 0, 0], [1, 0, 0]],
        channels=[POS + ROT, ROT, ROT],
    )
    np.testing.assert_allclose(joint_positions(m)[0], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], atol=1e-12)


def test_each_joint_uses_its_own_order_and_channel_order():
    # a root with channels rotations-first in ZXY order, against one positions-first in ZYX
    angles = np.array([25.0, -40.0, 70.0])  # about Z, Y, X
    zxy = [angles[0], angles[2], angles[1]]
    off = [[0, 0, 0], [0, 3, 1]]
    a = chain([[0, 0, 0, *angles, 0, 0, 0]], offsets=off, channels=[POS + ROT, ROT])
    b = chain(
        [[*zxy, 0, 0, 0, 0, 0, 0]],  # rotations first, then positions
        offsets=off,
        channels=[("Zrotation", "Xrotation", "Yrotation", "Xposition", "Yposition", "Zposition"), ROT],
    )
    # b's root: R = Rz Rx Ry, a different rotation; build the expected point with scipy
    rb = Rotation.from_euler("ZXY", zxy, degrees=True)
    np.testing.assert_allclose(joint_positions(b)[0, 1], rb.apply([0, 3, 1]), atol=1e-12)
    ra = Rotation.from_euler("ZYX", angles, degrees=True)
    np.testing.assert_allclose(joint_positions(a)[0, 1], ra.apply([0, 3, 1]), atol=1e-12)


def test_position_channels_replace_the_offset():
    m = chain(
        [[5, 6, 7, 0, 0, 0, 10, 20, 30, 0, 0, 0]],
        offsets=[[100, 100, 100], [1, 1, 1]],
        channels=[POS + ROT, POS + ROT],
    )
    np.testing.assert_allclose(joint_positions(m)[0], [[5, 6, 7], [15, 26, 37]])
    # only some components present: the others keep the offset
    m2 = chain([[4.0, 0, 0, 0]], offsets=[[1, 2, 3]], channels=[("Yposition", "Zrotation", "Yrotation", "Xrotation")])
    np.testing.assert_allclose(joint_positions(m2)[0, 0], [1, 4, 3])


def test_joint_without_rotation_channels_is_identity():
    m = chain([[0, 0, 0, 1, 2, 3]], offsets=[[0, 0, 0], [0, 1, 0], [0, 1, 0]], channels=[POS, (), ROT])
    q = local_quaternions(m)
    np.testing.assert_allclose(q[0, :2], [[1, 0, 0, 0]] * 2)
    np.testing.assert_allclose(joint_positions(m)[0], [[0, 0, 0], [0, 1, 0], [0, 2, 0]])


def test_random_tree_matches_scipy_composition():
    rng = np.random.default_rng(0)
    parents = np.array([-1, 0, 1, 1, 0, 4, 5])
    n = len(parents)
    orders = ["ZYX", "ZXY", "XYZ", "YZX", "ZX", "Y", "XZY"]
    channels = [POS + tuple(f"{c}rotation" for c in orders[0])] + [tuple(f"{c}rotation" for c in o) for o in orders[1:]]
    offsets = rng.normal(size=(n, 3))
    sk = Skeleton(tuple(f"j{i}" for i in range(n)), parents, offsets, channels)
    values = rng.uniform(-180, 180, (20, sk.n_channels))
    m = Motion(values=values, frame_time=0.01, skeleton=sk)
    p = joint_positions(m)
    starts = sk.channel_offsets()
    for f in range(values.shape[0]):
        world, pos = [], []
        for j in range(n):
            cols = values[f, starts[j] : starts[j + 1]]
            if j == 0:
                t, ang = cols[:3], cols[3:]
            else:
                t, ang = offsets[j], cols
            local = Rotation.from_euler(orders[j], ang, degrees=True)
            if parents[j] < 0:
                world.append(local)
                pos.append(t)
            else:
                world.append(world[parents[j]] * local)
                pos.append(pos[parents[j]] + world[parents[j]].apply(t))
        np.testing.assert_allclose(p[f], np.array(pos), atol=1e-10)


def test_forward_kinematics_agrees_with_joint_positions_and_inputs_untouched():
    angles = np.random.default_rng(1).uniform(-90, 90, (5, 9))
    m = chain(angles, offsets=[[0, 0, 0], [1, 2, 3]], channels=[POS + ROT, ROT])
    before = m.values.copy()
    p = forward_kinematics(local_quaternions(m), local_translations(m), m.skeleton.parents)
    np.testing.assert_array_equal(p, joint_positions(m))
    np.testing.assert_array_equal(m.values, before)


def test_rest_positions():
    offsets = [[1, 0, 0], [0, 2, 0], [0, 0, 3], [-1, 0, 0]]
    sk = Skeleton(("a", "b", "c", "d"), np.array([-1, 0, 1, 0]), offsets, [POS + ROT, ROT, ROT, ROT])
    np.testing.assert_allclose(rest_positions(sk), [[1, 0, 0], [1, 2, 0], [1, 2, 3], [0, 0, 0]])


def test_marker_data_is_reshaped_with_gaps():
    vals = np.arange(12, dtype=float).reshape(2, 6)
    vals[1, 3:] = np.nan
    m = Motion(values=vals, frame_time=0.01, markers=("a", "b"), format="c3d")
    p = joint_positions(m)
    assert p.shape == (2, 2, 3)
    np.testing.assert_array_equal(p[0, 1], [3, 4, 5])
    assert np.isnan(p[1, 1]).all()


def _read(path):
    from keyposes.io import read

    return read(path)


CONSTANT_BONES = [
    "cmu/01_01.bvh",
    "cmu/13_29.bvh",
    "other/cmu_daz_friendly/10_01.bvh",
    "other/cmu_3dsmax_friendly/131_01.bvh",
    "other/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh",
    "other/bandai_namco/dataset-1_walk_normal_001.bvh",
    "other/bandai_namco/dataset-1_kick_normal_001.bvh",
]


@pytest.mark.parametrize("name", CONSTANT_BONES)
def test_bone_lengths_stay_constant_on_real_clips(shared_data, name):
    m = _read(shared_data / name)
    sk = m.skeleton
    p = joint_positions(m)
    lengths = bone_lengths(p, sk.parents)
    # a joint whose position channels move is not a bone (the Bandai Hips under joint_Root is
    # the character's path); every other joint stays at its offset's distance from its parent
    moving = np.ptp(local_translations(m), axis=0).max(axis=1) > 1e-3
    bones = (sk.parents >= 0) & ~moving
    assert bones.sum() >= sk.n_joints - 2
    scale = np.abs(p).max()
    assert np.ptp(lengths[:, bones], axis=0).max() < 1e-10 * scale
    np.testing.assert_allclose(lengths[0, bones], np.linalg.norm(sk.offsets[bones], axis=1), rtol=1e-4, atol=1e-3)


def test_brekel_position_channels_are_per_frame_bone_vectors(shared_data):
    # Brekel writes 6 channels on every joint: the position channels are each joint's own
    # translation (the depth camera re-fits bone lengths per frame). Replacing the offset keeps
    # every bone within a few cm of its declared length; adding them would double the bones.
    m = _read(shared_data / "other/brekel/Brekel_03_11_2016_15_47_42_body1.bvh")
    sk = m.skeleton
    p = joint_positions(m)
    lengths = bone_lengths(p, sk.parents)[:, 1:]
    t = local_translations(m)[:, 1:]
    np.testing.assert_allclose(lengths, np.linalg.norm(t, axis=-1), atol=1e-9)
    declared = np.linalg.norm(sk.offsets[1:], axis=1)
    big = declared > 5
    ratio = lengths.mean(axis=0)[big] / declared[big]
    assert np.all(np.abs(ratio - 1) < 0.15)


def test_fk_is_fast_enough(shared_data):
    import time

    m = _read(shared_data / "cmu/13_29.bvh")
    # CPU seconds of this process, not wall time: a busy machine does not make it fail
    t0 = time.process_time()
    p = joint_positions(m)
    elapsed = time.process_time() - t0
    assert p.shape == (4593, 31, 3)
    assert elapsed < 5.0
