"""Quaternion and Euler functions against scipy's Rotation, and their identities."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keyposes import rotations as rot

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]
SHORT_ORDERS = ["X", "Y", "Z", "ZX", "XZ", "YX", "ZY"]


def _angles(rng, n, k=3):
    a = rng.uniform(-180, 180, (n, k))
    if k == 3:
        a[:, 1] /= 2  # middle angle in [-90, 90], where the decomposition is unique
    return a


def _same_rotation(qa, qb, atol=1e-12):
    return np.allclose(np.abs(np.sum(qa * qb, axis=-1)), 1.0, atol=atol)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_matches_scipy_intrinsic(order):
    rng = np.random.default_rng(1)
    a = _angles(rng, 500)
    q = rot.euler_to_quat(a, order)
    ref = Rotation.from_euler(order, a, degrees=True)
    assert _same_rotation(q, ref.as_quat(scalar_first=True))
    np.testing.assert_allclose(rot.quat_to_matrix(q), ref.as_matrix(), atol=1e-12)


def test_bvh_zyx_means_rz_ry_rx():
    a = np.array([30.0, -40.0, 75.0])
    rz, ry, rx = (Rotation.from_euler(ax, v, degrees=True).as_matrix() for ax, v in zip("zyx", a, strict=False))
    np.testing.assert_allclose(rot.quat_to_matrix(rot.euler_to_quat(a, "ZYX")), rz @ ry @ rx, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_round_trip(order):
    rng = np.random.default_rng(2)
    a = _angles(rng, 500)
    back = rot.quat_to_euler(rot.euler_to_quat(a, order), order)
    np.testing.assert_allclose(back, a, atol=1e-9)
    # a quaternion's negation is the same rotation and gives the same angles
    np.testing.assert_allclose(rot.quat_to_euler(-rot.euler_to_quat(a, order), order), a, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_matches_scipy_on_random_rotations(order):
    q = Rotation.random(300, random_state=3)
    ours = rot.quat_to_euler(q.as_quat(scalar_first=True), order)
    assert _same_rotation(rot.euler_to_quat(ours, order), q.as_quat(scalar_first=True))
    np.testing.assert_allclose(ours, q.as_euler(order, degrees=True), atol=1e-8)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [90.0, -90.0])
def test_gimbal_lock_gives_an_equivalent_rotation(order, middle):
    rng = np.random.default_rng(4)
    a = _angles(rng, 200)
    a[:, 1] = middle
    q = rot.euler_to_quat(a, order)
    back = rot.quat_to_euler(q, order)
    assert np.all(np.isfinite(back))
    np.testing.assert_allclose(back[:, 1], middle, atol=1e-6)
    np.testing.assert_allclose(back[:, 2], 0.0, atol=1e-12)
    assert np.max(rot.quat_angle(rot.euler_to_quat(back, order), q)) < 1e-6


@pytest.mark.parametrize("order", SHORT_ORDERS)
def test_short_orders_round_trip(order):
    rng = np.random.default_rng(5)
    a = rng.uniform(-179, 179, (300, len(order)))
    if len(order) == 2:
        a[:, 1] /= 2
    q = rot.euler_to_quat(a, order)
    ref = Rotation.from_euler(order, a, degrees=True).as_quat(scalar_first=True)
    assert _same_rotation(q, ref)
    np.testing.assert_allclose(rot.quat_to_euler(q, order), a, atol=1e-9)


def test_near_picks_the_original_turn_and_branch():
    a = np.array([[200.0, 100.0, -190.0]])  # beyond the principal ranges, as converters write
    q = rot.euler_to_quat(a, "ZYX")
    principal = rot.quat_to_euler(q, "ZYX")
    assert np.all(np.abs(principal[:, [0, 2]]) <= 180) and abs(principal[0, 1]) <= 90
    np.testing.assert_allclose(rot.quat_to_euler(q, "ZYX", near=a + 3.0), a, atol=1e-9)


def test_matrix_to_quat_inverts_quat_to_matrix():
    q = Rotation.random(1000, random_state=6).as_quat(scalar_first=True)
    # include the 180-degree rotations where a trace-based formula breaks down
    q[:3] = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    back = rot.matrix_to_quat(rot.quat_to_matrix(q))
    assert _same_rotation(back, q)
    assert np.all(back[:, 0] >= 0)


def test_quat_mul_composes_like_matrices_and_conj_inverts():
    a = Rotation.random(100, random_state=7)
    b = Rotation.random(100, random_state=8)
    qa, qb = a.as_quat(scalar_first=True), b.as_quat(scalar_first=True)
    np.testing.assert_allclose(rot.quat_to_matrix(rot.quat_mul(qa, qb)), a.as_matrix() @ b.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(rot.quat_mul(qa, rot.quat_conj(qa)), rot.identity(100), atol=1e-12)


def test_quat_rotate_matches_matrix():
    r = Rotation.random(50, random_state=9)
    v = np.random.default_rng(9).normal(size=(50, 3))
    np.testing.assert_allclose(rot.quat_rotate(r.as_quat(scalar_first=True), v), r.apply(v), atol=1e-12)
    # 90 degrees about Z takes x to y
    qz = rot.euler_to_quat([90.0], "Z")
    np.testing.assert_allclose(rot.quat_rotate(qz, [1.0, 0, 0]), [0, 1.0, 0], atol=1e-15)


def test_slerp_midpoint_and_ends():
    q0 = rot.euler_to_quat([0.0], "Z")
    q1 = rot.euler_to_quat([90.0], "Z")
    mid = rot.slerp(q0, q1, 0.5)
    assert _same_rotation(mid, rot.euler_to_quat([45.0], "Z"))
    assert _same_rotation(rot.slerp(q0, q1, 0.0), q0) and _same_rotation(rot.slerp(q0, q1, 1.0), q1)
    # the angle grows linearly with t
    t = np.linspace(0, 1, 11)
    ang = rot.quat_angle(rot.slerp(q0, q1, t), q0)
    np.testing.assert_allclose(ang, t * np.pi / 2, atol=1e-7)


def test_slerp_takes_the_short_way():
    q0 = rot.euler_to_quat([170.0], "Z")
    q1 = rot.euler_to_quat([-170.0], "Z")
    mid = rot.slerp(q0, q1, 0.5)
    assert _same_rotation(mid, rot.euler_to_quat([180.0], "Z"))
    # the sign of an end does not matter
    assert _same_rotation(rot.slerp(q0, -q1, 0.5), mid)


def test_slerp_of_equal_rotations_is_that_rotation():
    q = Rotation.random(5, random_state=10).as_quat(scalar_first=True)
    np.testing.assert_allclose(rot.slerp(q, q, 0.3), q, atol=1e-12)


def test_make_continuous_flips_signs_only():
    rng = np.random.default_rng(11)
    base = rot.slerp(rot.identity(), rot.euler_to_quat([300.0, 20.0, 10.0], "ZYX"), np.linspace(0, 1, 60))
    signs = rng.choice([-1.0, 1.0], size=60)
    signs[0] = 1.0
    noisy = base * signs[:, None]
    fixed = rot.make_continuous(noisy)
    np.testing.assert_allclose(fixed, base, atol=1e-12)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=-1) >= 0)
    # works on (n_frames, n_joints, 4) and leaves the input alone
    stack = np.stack([noisy, -noisy], axis=1)
    before = stack.copy()
    out = rot.make_continuous(stack)
    np.testing.assert_array_equal(stack, before)
    np.testing.assert_allclose(out[:, 0], base, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], -base, atol=1e-12)


def test_unwrap_degrees():
    a = np.array([170.0, 179.0, -179.0, -170.0, 175.0])
    np.testing.assert_allclose(rot.unwrap_degrees(a), [170, 179, 181, 190, 175])
    two = np.stack([a, -a], axis=1)
    np.testing.assert_allclose(rot.unwrap_degrees(two)[:, 1], [-170, -179, -181, -190, -175])


def test_quat_angle():
    q0 = rot.euler_to_quat([10.0, 0, 0], "ZYX")
    q1 = rot.euler_to_quat([70.0, 0, 0], "ZYX")
    assert rot.quat_angle(q0, q1) == pytest.approx(np.radians(60))
    assert rot.quat_angle(q0, -q1) == pytest.approx(np.radians(60))
    assert rot.quat_angle(q0, q0 * (1 + 1e-15)) == pytest.approx(0.0, abs=1e-6)
    r = Rotation.random(100, random_state=12)
    s = Rotation.random(100, random_state=13)
    np.testing.assert_allclose(
        rot.quat_angle(r.as_quat(scalar_first=True), s.as_quat(scalar_first=True)),
        (r.inv() * s).magnitude(),
        atol=1e-7,
    )


def test_bad_order_is_rejected():
    with pytest.raises(ValueError):
        rot.euler_to_quat([1.0, 2.0], "XX")
    with pytest.raises(ValueError):
        rot.euler_to_quat([1.0, 2.0, 3.0], "ZY")
