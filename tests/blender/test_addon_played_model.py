"""The add-on's filters and its model of what Blender plays equal the library's definitions
(no Blender needed: ``blender/keyposes_reduce/played.py`` and ``reduce.py`` import no bpy)."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.exporters._tangents import evaluate_cubic, fit_tangents
from keyposes.rotations import euler_filter, euler_to_quat, make_continuous, quat_to_matrix, unwrap_degrees

from builders import addon_module

reduce, played = addon_module("reduce"), addon_module("played")


def _wrapped_angles(rng, n=300):
    """Smooth angles wrapped into [-180, 180), with gimbal-flipped stretches."""
    t = np.linspace(0, 6, n)[:, None]
    a = np.concatenate([170 * np.sin(t + [0.0, 1.0, 2.0]) + 40 * t], axis=1)
    alt = np.stack([a[:, 0] + 180, 180 - a[:, 1], a[:, 2] + 180], axis=1)
    flip = (np.arange(n) // 37) % 2 == 1
    a = np.where(flip[:, None], alt, a) + rng.normal(scale=0.1, size=a.shape)
    return (a + 180) % 360 - 180


def test_filters_are_the_librarys():
    rng = np.random.default_rng(7)
    a = _wrapped_angles(rng)
    np.testing.assert_array_equal(played.unwrap_degrees(a), unwrap_degrees(a))
    np.testing.assert_allclose(played.euler_filter(a), euler_filter(a), atol=1e-9)
    assert np.abs(np.diff(played.euler_filter(a), axis=0)).max() < 30  # no wrap, no flip left
    q = rng.normal(size=(200, 3, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    np.testing.assert_array_equal(played.make_continuous(q), make_continuous(q))


@pytest.mark.parametrize("mode", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_blender_euler_modes_and_their_filter(mode):
    rng = np.random.default_rng(1)
    xyz = np.radians(rng.uniform(-180, 180, size=(50, 3)))
    # Blender's mode "XYZ" turns about X first: R = Rz Ry Rx, the library's order "ZYX"
    order = mode[::-1]
    deg = np.degrees(xyz)[:, ["XYZ".index(c) for c in order]]
    want = quat_to_matrix(euler_to_quat(deg, order))
    np.testing.assert_allclose(played.euler_matrices(xyz, mode), want, atol=1e-12)
    # the filter keeps every frame's rotation and removes the wraps
    in_mode_order = _wrapped_angles(rng)  # flips are equivalent triples in the mode's letter order
    wrapped = np.radians(in_mode_order[:, np.argsort(["XYZ".index(c) for c in mode])])
    assert np.degrees(np.abs(np.diff(wrapped, axis=0))).max() > 180
    out = played.euler_filter_mode(wrapped, mode)
    np.testing.assert_allclose(played.euler_matrices(out, mode), played.euler_matrices(wrapped, mode), atol=1e-9)
    assert np.degrees(np.abs(np.diff(out, axis=0))).max() < 30


def test_cubic_is_the_librarys_fit_and_hermite():
    rng = np.random.default_rng(2)
    X = np.cumsum(rng.normal(size=(120, 5)), axis=0)
    keys = np.array([0, 1, 3, 17, 40, 41, 90, 119])
    a, b = played.fit_tangents(keys, X)
    la, lb = fit_tangents(keys, X, 1.0)
    np.testing.assert_allclose(a, la, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b, lb, rtol=1e-12, atol=1e-12)
    rebuilt = played._rebuild(X, keys, "BEZIER")
    np.testing.assert_allclose(rebuilt, evaluate_cubic(keys.astype(float), X[keys], a, b, np.arange(120.0)), atol=1e-9)


def _chain(n_frames=80, seed=0):
    """Three bones in a chain, the first quaternion, the others Euler, all channels animated."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 3, n_frames)[:, None]
    q = np.concatenate([np.cos(t), np.sin(t) * [0.6, 0.0, 0.8]], axis=1)
    q[::3] *= -1  # Blender's BVH import flips signs like this
    quats = np.tile(np.array([1.0, 0, 0, 0]), (n_frames, 3, 1))
    quats[:, 0] = q
    eulers = np.zeros((n_frames, 3, 3))
    eulers[:, 1] = np.radians((170 * np.sin(t * [1.0, 2.0, 3.0]) + 180) % 360 - 180)
    eulers[:, 2] = np.radians(30 * np.cos(t * [1.0, 0.5, 2.0]))
    loc = np.zeros((n_frames, 3, 3))
    loc[:, 0] = np.cumsum(rng.normal(scale=0.01, size=(n_frames, 3)), axis=0)
    rest = np.tile(np.eye(4), (3, 1, 1))
    rest[1:, 1, 3] = 1.0  # each child one unit along its parent's Y
    ch = played.Channels(
        ["QUATERNION", "XYZ", "ZXY"], loc, np.ones((n_frames, 3, 3)), quats, eulers, np.array([True, True, True])
    )
    return ch, rest, np.array([-1, 0, 1])


def test_played_heads_is_nlerp_and_euler_blends():
    ch, rest, parents = _chain()
    assert np.all(np.sum(ch.quaternions[1:, 0] * ch.quaternions[:-1, 0], axis=-1) > 0)  # signs fixed
    keys = np.array([0, 25, 26, 60, 79])
    got = played.played_heads(ch, rest, parents, keys)
    # by hand: per-component linear blends, the quaternion normalised, Euler angles to matrices
    seg = np.clip(np.searchsorted(keys, np.arange(80), side="right") - 1, 0, len(keys) - 2)
    s = ((np.arange(80) - keys[seg]) / (keys[seg + 1] - keys[seg]))[:, None]
    q = (1 - s) * ch.quaternions[keys[seg], 0] + s * ch.quaternions[keys[seg + 1], 0]
    e = (1 - s[:, None]) * ch.eulers[keys[seg]] + s[:, None] * ch.eulers[keys[seg + 1]]
    loc = (1 - s) * ch.locations[keys[seg], 0] + s * ch.locations[keys[seg + 1], 0]
    R0 = played._quat_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))
    R1 = played.euler_matrices(e[:, 1], "XYZ")
    # bone 2's own rotation (ZXY) moves no head: the heads of a chain are its parents' doing
    y = np.array([0.0, 1.0, 0.0])
    p1 = loc + np.einsum("fij,j->fi", R0, y)
    p2 = p1 + np.einsum("fij,j->fi", R0 @ R1, y)
    np.testing.assert_allclose(got[:, 0], loc, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], p1, atol=1e-12)
    np.testing.assert_allclose(got[:, 2], p2, atol=1e-12)


def test_segment_error_and_repair():
    ch, rest, parents = _chain(seed=3)
    heads = played.played_heads(ch, rest, parents, np.arange(80)) * 100.0  # the frames themselves
    joints = np.arange(3)

    def seg(a, b):
        return played.segment_error_cm(ch, rest, parents, heads, 100.0, joints, a, b)

    keys = np.array([0, 30, 79])
    whole = np.linalg.norm(played.played_heads(ch, rest, parents, keys) * 100.0 - heads, axis=-1)
    assert max(seg(0, 30), seg(30, 79)) == pytest.approx(whole.max(), rel=1e-12)
    budget = 0.25 * whole.max()
    fixed = reduce.repair(keys, budget, seg)
    assert set(keys) <= set(fixed.tolist()) and len(fixed) > len(keys)
    err = np.linalg.norm(played.played_heads(ch, rest, parents, fixed) * 100.0 - heads, axis=-1).max()
    assert err <= budget
    # the fewest inside a segment: no key of the repair can be dropped
    for i in range(1, len(fixed) - 1):
        if fixed[i] not in keys:
            assert seg(fixed[i - 1], fixed[i + 1]) > budget
    np.testing.assert_array_equal(reduce.repair(fixed, budget, seg), fixed)  # within budget: unchanged
