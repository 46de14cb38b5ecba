"""Pure functions on unit quaternions and Euler angles.

Conventions
-----------
* Quaternions are arrays of shape ``(..., 4)`` laid out ``(w, x, y, z)``; they act on column
  vectors, ``v' = q v q*``, and ``quat_mul(a, b)`` is the rotation "first ``b``, then ``a``"
  (the same as the matrix product ``A @ B``).
* Euler angles are in degrees, in the order of the letters of ``order``: ``order="ZYX"`` with
  ``angles[..., 0]`` about Z, ``[..., 1]`` about Y, ``[..., 2]`` about X means
  ``R = Rz @ Ry @ Rx`` (intrinsic rotations, BVH's ``Zrotation Yrotation Xrotation``). This is
  ``scipy.spatial.transform.Rotation.from_euler("ZYX", angles, degrees=True)``.
* An order may have fewer than three letters (a BVH joint with only ``Zrotation Xrotation``);
  letters are distinct.

The functions are hand-written on ``(..., 4)`` arrays rather than going through
``scipy.spatial.transform.Rotation`` because the motion code works on
``(n_frames, n_joints, 4)`` stacks, mixes rotation orders between joints, needs Euler orders
with fewer than three axes and the ``near=`` branch choice of :func:`quat_to_euler`, and
because building ``Rotation`` objects for every joint of every call costs more than the
arithmetic. They are tested against scipy.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "AXES",
    "identity",
    "quat_normalize",
    "quat_mul",
    "quat_conj",
    "quat_rotate",
    "quat_to_matrix",
    "matrix_to_quat",
    "euler_to_quat",
    "quat_to_euler",
    "slerp",
    "nlerp",
    "make_continuous",
    "unwrap_degrees",
    "quat_angle",
    "euler_alternative",
    "euler_filter",
]

AXES = {"X": 0, "Y": 1, "Z": 2}

# Frames per block where a function runs along time on long takes (see docs/scaling.md).
_BLOCK_FRAMES = 4096


def _check_order(order: str) -> str:
    order = str(order).upper()
    if not order or len(order) > 3 or any(c not in AXES for c in order) or len(set(order)) != len(order):
        raise ValueError(f"rotation order must be 1 to 3 distinct letters from X, Y, Z, got {order!r}")
    return order


def identity(shape=()) -> np.ndarray:
    """Identity quaternions, shape ``shape + (4,)``."""
    shape = (shape,) if np.isscalar(shape) else tuple(shape)
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def quat_normalize(q) -> np.ndarray:
    """Unit quaternions, shape (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product ``a b``: the rotation ``b`` followed by ``a``.

    Parameters
    ----------
    a, b : array_like of shape (..., 4), (w, x, y, z)
        Broadcast against each other.

    Returns
    -------
    ndarray of shape (..., 4)
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q) -> np.ndarray:
    """Conjugate ``(w, -x, -y, -z)``, the inverse of a unit quaternion; shape (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_rotate(q, v) -> np.ndarray:
    """Rotate vectors by unit quaternions.

    Parameters
    ----------
    q : array_like of shape (..., 4), (w, x, y, z)
    v : array_like of shape (..., 3)
        Broadcast against ``q[..., :3]``.

    Returns
    -------
    ndarray of shape (..., 3)
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    # v' = v + 2 w (u x v) + 2 u x (u x v), cheaper than two Hamilton products
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices of unit quaternions.

    Parameters
    ----------
    q : array_like of shape (..., 4), (w, x, y, z)

    Returns
    -------
    ndarray of shape (..., 3, 3)
        Acting on column vectors.
    """
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        [
            1 - 2 * (yy + zz),
            2 * (xy - wz),
            2 * (xz + wy),
            2 * (xy + wz),
            1 - 2 * (xx + zz),
            2 * (yz - wx),
            2 * (xz - wy),
            2 * (yz + wx),
            1 - 2 * (xx + yy),
        ],
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m) -> np.ndarray:
    """Unit quaternions of rotation matrices (Shepperd's method, stable for every angle).

    Parameters
    ----------
    m : array_like of shape (..., 3, 3)
        Rotation matrices acting on column vectors.

    Returns
    -------
    ndarray of shape (..., 4), (w, x, y, z), with ``w >= 0``.
    """
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # Each candidate divides by the largest of 4w^2, 4x^2, 4y^2, 4z^2, so none loses precision.
    m10, m20, m21 = m[..., 1, 0], m[..., 2, 0], m[..., 2, 1]
    m01, m02, m12 = m[..., 0, 1], m[..., 0, 2], m[..., 1, 2]
    cands = np.stack(
        [
            np.stack([1 + trace, m21 - m12, m02 - m20, m10 - m01], -1),
            np.stack([m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20], -1),
            np.stack([m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21], -1),
            np.stack([m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22], -1),
        ],
        axis=-2,
    )
    best = np.argmax(np.stack([trace, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = quat_normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def _axis_quat(axis: int, angle_rad) -> np.ndarray:
    half = 0.5 * np.asarray(angle_rad, dtype=np.float64)
    q = np.zeros(half.shape + (4,))
    q[..., 0] = np.cos(half)
    q[..., 1 + axis] = np.sin(half)
    return q


def euler_to_quat(angles_deg, order: str) -> np.ndarray:
    """Quaternions of intrinsic Euler angles (BVH channel semantics).

    Parameters
    ----------
    angles_deg : array_like of shape (..., len(order))
        Degrees, in the order of the letters of ``order``.
    order : str
        1 to 3 distinct letters, e.g. ``"ZYX"`` for ``R = Rz @ Ry @ Rx``, ``"ZX"``, ``"Y"``.

    Returns
    -------
    ndarray of shape (..., 4), (w, x, y, z)
    """
    order = _check_order(order)
    a = np.radians(np.asarray(angles_deg, dtype=np.float64))
    if a.shape[-1:] != (len(order),):
        raise ValueError(f"angles must have shape (..., {len(order)}) for order {order!r}, got {a.shape}")
    q = _axis_quat(AXES[order[0]], a[..., 0])
    for i in range(1, len(order)):
        q = quat_mul(q, _axis_quat(AXES[order[i]], a[..., i]))
    return q


def _complete_order(order: str) -> str:
    # The missing axes go last: a rotation of the form Ri Rj decomposes in order "ijk" with
    # the k angle zero, so dropping it is exact for every rotation the short order can express.
    return order + "".join(c for c in "XYZ" if c not in order)


def quat_to_euler(q, order: str, *, near=None) -> np.ndarray:
    """Intrinsic Euler angles (degrees) of quaternions; the inverse of :func:`euler_to_quat`.

    Parameters
    ----------
    q : array_like of shape (..., 4), (w, x, y, z)
        Need not be normalised.
    order : str
        1 to 3 distinct letters, as in :func:`euler_to_quat`.
    near : array_like of shape (..., len(order)), optional
        Degrees. If given, each result is the equivalent set of angles closest to ``near``
        (over both Tait-Bryan solutions and every multiple of 360 degrees), which keeps
        rebuilt channels in the same range and branch as the originals.

    Returns
    -------
    ndarray of shape (..., len(order))
        Degrees. Without ``near``: the first and last angle in (-180, 180], the middle one in
        [-90, 90]. At gimbal lock (middle angle +-90) the last angle is set to 0 and the first
        carries the whole remaining rotation. For orders with fewer than three letters the
        result is exact when ``q`` is a rotation that order can express, and otherwise the
        angles of the three-axis decomposition with the missing axes dropped.
    """
    order = _check_order(order)
    full = _complete_order(order)
    i, j, k = (AXES[c] for c in full)
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders XYZ, YZX, ZXY
    m = quat_to_matrix(quat_normalize(q))
    sin_b = s * m[..., i, k]
    cos_b = np.hypot(m[..., i, i], m[..., i, j])
    b = np.arctan2(sin_b, cos_b)
    a = np.arctan2(-s * m[..., j, k], m[..., k, k])
    c = np.arctan2(-s * m[..., i, j], m[..., i, i])
    # Near gimbal lock the formulas above divide noise by noise; put all of the rotation about
    # the shared axis into the first angle (c = 0): R = Ri(a) Rj(b), read a off column j.
    locked = cos_b < 1e-9
    if np.any(locked):
        a_lock = np.arctan2(s * m[..., k, j], m[..., j, j])
        a = np.where(locked, a_lock, a)
        c = np.where(locked, 0.0, c)
    angles = np.degrees(np.stack([a, b, c], axis=-1))
    angles = np.where(angles <= -180.0, angles + 360.0, angles)
    if len(order) == 3 and near is not None:
        # (a + 180, 180 - b, c + 180) is the same rotation: choose the branch nearer `near`
        alt = np.stack([angles[..., 0] + 180.0, 180.0 - angles[..., 1], angles[..., 2] + 180.0], axis=-1)
        near_arr = np.asarray(near, dtype=np.float64)
        d0 = np.abs(_wrap_near(angles, near_arr) - near_arr).sum(-1)
        d1 = np.abs(_wrap_near(alt, near_arr) - near_arr).sum(-1)
        angles = np.where((d1 < d0)[..., None], alt, angles)
    angles = angles[..., : len(order)]
    if near is not None:
        angles = _wrap_near(angles, np.asarray(near, dtype=np.float64)[..., : len(order)])
    return angles


def _wrap_near(angles, near):
    """``angles`` shifted by whole turns to lie within 180 degrees of ``near``."""
    return angles + 360.0 * np.round((near - angles) / 360.0)


def slerp(q0, q1, t) -> np.ndarray:
    """Spherical linear interpolation along the shorter arc.

    Parameters
    ----------
    q0, q1 : array_like of shape (..., 4), (w, x, y, z)
        Unit quaternions; ``q1`` is negated where ``<q0, q1> < 0`` so the path is the short one.
    t : float or array_like of shape (...)
        0 gives ``q0``, 1 gives ``q1`` (up to sign); broadcast against ``q0[..., 0]``.

    Returns
    -------
    ndarray of shape (..., 4)
        Unit quaternions.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    # Nearly equal rotations: the weights sin((1-t)θ)/sinθ tend to (1-t, t); use them directly.
    small = sin_theta < 1e-8
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


def nlerp(q0, q1, t) -> np.ndarray:
    """Normalised linear interpolation along the shorter arc: ``normalize((1 - t) q0 + t q1)``.

    What an engine plays when it blends the four components of quaternion keys independently
    and normalises the result (Blender's quaternion F-curves, Unity's animation curves). It
    follows the same great-circle arc as :func:`slerp`, not at constant speed: slower near the
    keys, faster in the middle (see ``docs/selectors.md``, the nlerp bound).

    Parameters
    ----------
    q0, q1 : array_like of shape (..., 4), (w, x, y, z)
        Unit quaternions; ``q1`` is negated where ``<q0, q1> < 0`` so the path is the short one
        (then ``(1 - t) q0 + t q1`` never passes through 0).
    t : float or array_like of shape (...)
        0 gives ``q0``, 1 gives ``q1`` (up to sign); broadcast against ``q0[..., 0]``.

    Returns
    -------
    ndarray of shape (..., 4)
        Unit quaternions.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    return quat_normalize((1.0 - t) * q0 + t * q1)


def make_continuous(q) -> np.ndarray:
    """Flip quaternion signs so consecutive frames lie in the same hemisphere.

    Parameters
    ----------
    q : array_like of shape (n_frames, ..., 4), (w, x, y, z)

    Returns
    -------
    ndarray of the same shape
        ``q[t]`` negated where ``<q[t], q'[t-1]> < 0`` (``q'`` being the already-fixed frame),
        so the first frame is kept and every rotation is unchanged.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[0] < 2:
        return q.copy()
    # A frame's sign flips once for every negative dot product before it. Done in blocks of
    # frames with the parity carried over, so the temporaries stay small on long takes; the
    # result is the same for every block size.
    out = np.empty_like(q)
    out[0] = q[0]
    parity = np.zeros(q.shape[1:-1], dtype=np.int64)
    for start in range(1, q.shape[0], _BLOCK_FRAMES):
        stop = min(start + _BLOCK_FRAMES, q.shape[0])
        dots = np.sum(q[start:stop] * q[start - 1 : stop - 1], axis=-1)
        flips = (np.cumsum(dots < 0, axis=0) + parity) % 2
        out[start:stop] = q[start:stop] * (1.0 - 2.0 * flips)[..., None]
        parity = flips[-1]
    return out


def unwrap_degrees(a) -> np.ndarray:
    """Remove 360-degree jumps over time.

    Parameters
    ----------
    a : array_like of shape (n_frames, ...)
        Degrees.

    Returns
    -------
    ndarray of the same shape
        Each step of more than 180 degrees between consecutive frames is replaced by its
        complement (179 -> -179 becomes 179 -> 181); the first frame is kept.
    """
    a = np.asarray(a, dtype=np.float64)
    if a.shape[0] < 2:
        return a.copy()
    # np.unwrap(a, period=360, axis=0), step for step, in blocks of frames: the running sum
    # of corrections is carried into each block as the first term of its cumulative sum, so
    # the additions happen in the same order and the result is bitwise np.unwrap's, while
    # the temporaries (np.unwrap makes five of the input's size) stay small.
    out = np.empty_like(a)
    out[0] = a[0]
    carry = np.zeros((1,) + a.shape[1:])
    for start in range(1, a.shape[0], _BLOCK_FRAMES):
        stop = min(start + _BLOCK_FRAMES, a.shape[0])
        dd = np.diff(a[start - 1 : stop], axis=0)
        ddmod = np.mod(dd + 180.0, 360.0) - 180.0
        np.copyto(ddmod, 180.0, where=(ddmod == -180.0) & (dd > 0))
        correction = ddmod - dd
        np.copyto(correction, 0.0, where=np.abs(dd) < 180.0)
        cum = np.cumsum(np.concatenate([carry, correction]), axis=0)[1:]
        out[start:stop] = a[start:stop] + cum
        carry = cum[-1:]
    return out


def quat_angle(qa, qb) -> np.ndarray:
    """Angle of the rotation between two orientations, ``2 arccos |<qa, qb>|``.

    Parameters
    ----------
    qa, qb : array_like of shape (..., 4), (w, x, y, z)
        Unit quaternions, broadcast against each other.

    Returns
    -------
    ndarray of shape (...)
        Radians in [0, pi]; ``q`` and ``-q`` count as the same rotation.
    """
    qa = np.asarray(qa, dtype=np.float64)
    qb = np.asarray(qb, dtype=np.float64)
    dot = np.abs(np.sum(qa * qb, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def euler_alternative(angles) -> np.ndarray:
    """The other Euler triple of the same rotation: ``(a + 180, 180 - b, c + 180)``.

    For an order with three distinct axes ``i, j, k`` (intrinsic, ``R = R_i(a) R_j(b) R_k(c)``):
    a half-turn about ``i`` reverses rotations about the perpendicular ``j``, so
    ``R_i(180) R_j(180 - b) = R_j(b - 180) R_i(180)``, and two half-turns about perpendicular axes
    make one about the third, ``R_i(180) R_k(180) = R_j(180)``. Hence
    ``R_i(a + 180) R_j(180 - b) R_k(c + 180) = R_i(a) R_j(b - 180) R_j(180) R_k(c) = R``.

    Parameters
    ----------
    angles : array_like of shape (..., 3)
        Degrees, in the order's letter order.

    Returns
    -------
    ndarray of shape (..., 3)
    """
    a = np.asarray(angles, dtype=np.float64)
    return np.stack([a[..., 0] + 180.0, 180.0 - a[..., 1], a[..., 2] + 180.0], axis=-1)


def _turn_distance(x, y) -> np.ndarray:
    """Sum over the last axis of |x - y| with each difference taken modulo 360 into [-180, 180]."""
    d = x - y
    return np.abs(d - 360.0 * np.round(d / 360.0)).sum(-1)


def euler_filter(angles) -> np.ndarray:
    """Euler angles made continuous over time, as DCCs filter them after import.

    Each frame takes whichever of its two equivalent triples (itself, or
    :func:`euler_alternative`), shifted by whole turns per angle, lies nearer to the previous
    filtered frame (sum of absolute differences), and the result is unwrapped. Every frame's
    rotation is unchanged; a gimbal flip (an exporter switching between the two triples) and
    360-degree jumps disappear, so the angles move only as far as the pose does.

    The choice needs no loop over frames: ``alt(x) - alt(y)`` and ``x - y`` have the same
    absolute differences modulo 360, and so do ``alt(x) - y`` and ``x - alt(y)``. So whether
    frame ``t`` is on the same triple as frame ``t - 1`` depends on the raw frames alone
    (switch when the alternative of ``t`` is strictly nearer to ``t - 1`` than ``t`` is; ties
    keep the triple), and the triple used is the parity of the switches so far.

    Parameters
    ----------
    angles : array_like of shape (n_frames, ..., 3)
        Degrees; the last axis holds one joint's three angles in its order (any of the six
        orders with three distinct axes: the filter does not depend on which).

    Returns
    -------
    ndarray of the same shape
        The first frame is kept as it is.
    """
    a = np.array(angles, dtype=np.float64)
    if a.ndim < 2 or a.shape[-1] != 3:
        raise ValueError(f"angles must have shape (n_frames, ..., 3), got {a.shape}")
    if a.shape[0] < 2:
        return a
    alt = euler_alternative(a)
    switch = _turn_distance(alt[1:], a[:-1]) < _turn_distance(a[1:], a[:-1])
    use_alt = np.concatenate(
        [np.zeros((1,) + switch.shape[1:], dtype=bool), np.cumsum(switch, axis=0) % 2 == 1], axis=0
    )
    return unwrap_degrees(np.where(use_alt[..., None], alt, a))
