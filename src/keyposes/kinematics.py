"""Forward kinematics: local rotations and translations to world joint positions.

BVH semantics, as used throughout (see ``docs/kinematics.md``):

* A joint's rotation channels, in file order, give ``R = R_c1 @ R_c2 @ R_c3`` (intrinsic);
  joints without rotation channels do not rotate.
* A joint's position channels, when present, *replace* the matching components of its
  ``OFFSET`` (they are the joint's translation in its parent's frame); components without a
  channel keep the offset. This is the reading under which the Bandai Namco and Brekel files
  (6 channels on every joint) keep constant bone lengths: their per-joint position channels
  repeat the offsets, so adding them would double every bone. MakeHuman's files mean the
  opposite (values near 0 added to the offset); the reader tells them apart by the bone
  lengths and marks such joints in ``Skeleton.additive_positions``, whose channels are added.
* Translation is applied before the joint's own rotation, whatever the channel order:
  ``world_j = world_parent @ T(t_j) @ R_j``.

Everything is vectorised over frames with a single loop over joints.
"""

from __future__ import annotations

import numpy as np

from keyposes.motion import POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton
from keyposes.rotations import euler_to_quat

__all__ = [
    "local_quaternions",
    "local_translations",
    "forward_kinematics",
    "joint_positions",
    "positions_and_quaternions",
    "rest_positions",
    "end_site_positions",
    "bone_lengths",
]


def _rotation_columns(skeleton: Skeleton, j: int, base: int) -> tuple[list[int], str]:
    cols = [base + i for i, c in enumerate(skeleton.channels[j]) if c in ROTATION_CHANNELS]
    return cols, skeleton.rotation_order(j)


def _require_skeleton(motion: Motion) -> Skeleton:
    if motion.skeleton is None:
        raise ValueError("marker data has no skeleton (no joint rotations or translations)")
    return motion.skeleton


def local_quaternions(motion: Motion, values=None) -> np.ndarray:
    """Each joint's rotation relative to its parent.

    Parameters
    ----------
    motion : Motion
        Skeletal data.
    values : array_like of shape (n_frames, n_channels), optional
        Channel values to use instead of ``motion.values`` (degrees, file units), e.g. rebuilt
        ones; the skeleton's channel layout gives their meaning.

    Returns
    -------
    ndarray of shape (n_frames, n_joints, 4), (w, x, y, z)
        Identity for joints without rotation channels; each joint's own rotation order.
    """
    skeleton = _require_skeleton(motion)
    values = motion.values if values is None else np.asarray(values, dtype=np.float64)
    q = np.empty((values.shape[0], skeleton.n_joints, 4))
    for s in _blocks(values.shape[0], BLOCK_FRAMES):
        q[s] = _local_quaternions_block(skeleton, values[s])
    return q


def _local_quaternions_block(skeleton: Skeleton, values: np.ndarray) -> np.ndarray:
    # One block at a time: the Euler-to-quaternion temporaries stay in cache. Elementwise
    # arithmetic, so the result does not depend on the block size.
    starts = skeleton.channel_offsets()
    q = np.zeros((values.shape[0], skeleton.n_joints, 4))
    q[..., 0] = 1.0
    for j in range(skeleton.n_joints):
        cols, order = _rotation_columns(skeleton, j, starts[j])
        if cols:
            q[:, j] = euler_to_quat(values[:, cols], order)
    return q


def local_translations(motion: Motion, values=None) -> np.ndarray:
    """Each joint's translation in its parent's frame (offset, replaced by position channels or,
    on joints marked in ``Skeleton.additive_positions``, plus them).

    Parameters
    ----------
    motion : Motion
        Skeletal data.
    values : array_like of shape (n_frames, n_channels), optional
        Channel values to use instead of ``motion.values``.

    Returns
    -------
    ndarray of shape (n_frames, n_joints, 3)
        File length units.
    """
    skeleton = _require_skeleton(motion)
    values = motion.values if values is None else np.asarray(values, dtype=np.float64)
    starts = skeleton.channel_offsets()
    t = np.broadcast_to(skeleton.offsets, (values.shape[0],) + skeleton.offsets.shape).copy()
    additive = skeleton.additive_positions
    for j in range(skeleton.n_joints):
        for i, c in enumerate(skeleton.channels[j]):
            if c in POSITION_CHANNELS:
                if additive and additive[j]:
                    t[:, j, POSITION_CHANNELS.index(c)] += values[:, starts[j] + i]
                else:
                    t[:, j, POSITION_CHANNELS.index(c)] = values[:, starts[j] + i]
    return t


#: Frames per block of the forward kinematics: every temporary is (n_joints, 3, 3, block)
#: float64, about 2.3 MB for 31 joints, which stays in cache, and memory does not grow with
#: the take beyond the outputs (see ``docs/scaling.md``).
BLOCK_FRAMES = 1024


def _blocks(n_frames: int, block: int):
    for start in range(0, n_frames, block):
        yield slice(start, min(start + block, n_frames))


def _matrices_jm(q):
    """Rotation matrices of quaternions given joint-major, (J, 4, F) -> (J, 3, 3, F).

    The same arithmetic, term for term, as :func:`keyposes.rotations.quat_to_matrix`.
    """
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty((q.shape[0], 3, 3, q.shape[2]))
    m[:, 0, 0] = 1 - 2 * (yy + zz)
    m[:, 0, 1] = 2 * (xy - wz)
    m[:, 0, 2] = 2 * (xz + wy)
    m[:, 1, 0] = 2 * (xy + wz)
    m[:, 1, 1] = 1 - 2 * (xx + zz)
    m[:, 1, 2] = 2 * (yz - wx)
    m[:, 2, 0] = 2 * (xz - wy)
    m[:, 2, 1] = 2 * (yz + wx)
    m[:, 2, 2] = 1 - 2 * (xx + yy)
    return m


def _world_block(q, t, parents):
    """World rotations (J, 3, 3, F) and positions (J, 3, F) of one block, joint-major.

    Joint-major with frames last, every operation is on contiguous rows of F numbers: the
    3 x 3 products are written out (each entry a sum of three products, left to right), so
    a block's result does not depend on the block size.
    """
    local_m = _matrices_jm(np.ascontiguousarray(q.transpose(1, 2, 0)))
    tj = np.ascontiguousarray(t.transpose(1, 2, 0))
    world_m = np.empty_like(local_m)
    world_p = np.empty_like(tj)
    for j, p in enumerate(parents):
        if p < 0:
            world_m[j] = local_m[j]
            world_p[j] = tj[j]
            continue
        A, B, v = world_m[p], local_m[j], tj[j]
        for a in range(3):
            for b in range(3):
                world_m[j, a, b] = A[a, 0] * B[0, b] + A[a, 1] * B[1, b] + A[a, 2] * B[2, b]
            world_p[j, a] = world_p[p, a] + (A[a, 0] * v[0] + A[a, 1] * v[1] + A[a, 2] * v[2])
    return world_m, world_p


def _world(local_q, translations, parents, *, block: int = BLOCK_FRAMES, rotations: bool = True):
    """World rotation matrices (n_frames, n_joints, 3, 3) (or None) and positions (n_frames, n_joints, 3).

    Computed ``block`` frames at a time; the result is the same for every block size.
    """
    n_frames, n_joints = local_q.shape[:2]
    world_p = np.empty((n_frames, n_joints, 3))
    world_m = np.empty((n_frames, n_joints, 3, 3)) if rotations else None
    for s in _blocks(n_frames, block):
        m, p = _world_block(local_q[s], translations[s], parents)
        world_p[s] = p.transpose(2, 0, 1)
        if world_m is not None:
            world_m[s] = m.transpose(3, 0, 1, 2)
    return world_m, world_p


def forward_kinematics(local_q, translations, parents) -> np.ndarray:
    """World joint positions from local rotations and translations.

    Parameters
    ----------
    local_q : array_like of shape (n_frames, n_joints, 4), (w, x, y, z)
        Rotation of each joint relative to its parent (need not be sign-continuous).
    translations : array_like of shape (n_frames, n_joints, 3)
        Translation of each joint in its parent's frame (roots: in the world), any length unit.
    parents : array_like of shape (n_joints,), int
        Parent index, ``-1`` for a root; parents come before children.

    Returns
    -------
    ndarray of shape (n_frames, n_joints, 3)
        World positions, in the unit of ``translations``. Computed in blocks of
        :data:`BLOCK_FRAMES` frames, so the memory beyond the result does not grow with the
        frames.
    """
    local_q = np.asarray(local_q, dtype=np.float64)
    translations = np.broadcast_to(np.asarray(translations, dtype=np.float64), local_q.shape[:-1] + (3,))
    return _world(local_q, translations, np.asarray(parents), rotations=False)[1]


def joint_positions(motion: Motion, values=None) -> np.ndarray:
    """World positions of every joint origin in every frame.

    Parameters
    ----------
    motion : Motion
        Skeletal or marker data.
    values : array_like of shape (n_frames, n_channels), optional
        Channel values to use instead of ``motion.values``.

    Returns
    -------
    ndarray of shape (n_frames, n_joints, 3)
        File length units (multiply by ``motion.cm_per_unit`` for centimetres). For marker
        data: the markers, shape (n_frames, n_markers, 3), NaN in gaps.
    """
    if motion.skeleton is None:
        vals = motion.values if values is None else np.asarray(values, dtype=np.float64)
        return vals.reshape(vals.shape[0], -1, 3).copy()
    return positions_and_quaternions(motion, values)[0]


def positions_and_quaternions(motion: Motion, values=None, *, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and local joint rotations in one pass over the frames.

    The same numbers as ``(joint_positions(motion, values) * scale,
    local_quaternions(motion, values))``, computed :data:`BLOCK_FRAMES` frames at a time,
    so that no (n_frames, n_joints, 3, 3) matrix stack or other full-length temporary is
    ever held: the memory is the two results.

    Parameters
    ----------
    motion : Motion
        Skeletal data.
    values : array_like of shape (n_frames, n_channels), optional
        Channel values to use instead of ``motion.values``.
    scale : float, default 1.0
        Multiplies the positions (``motion.cm_per_unit`` for centimetres).

    Returns
    -------
    positions : ndarray of shape (n_frames, n_joints, 3)
    quaternions : ndarray of shape (n_frames, n_joints, 4), (w, x, y, z)
    """
    skeleton = _require_skeleton(motion)
    values = motion.values if values is None else np.asarray(values, dtype=np.float64)
    n = values.shape[0]
    positions = np.empty((n, skeleton.n_joints, 3))
    q = np.empty((n, skeleton.n_joints, 4))
    for s in _blocks(n, BLOCK_FRAMES):
        q[s] = _local_quaternions_block(skeleton, values[s])
        t = local_translations(motion, values[s])
        p = _world_block(q[s], t, skeleton.parents)[1].transpose(2, 0, 1)
        positions[s] = p * scale if scale != 1.0 else p
    return positions, q


def end_site_positions(motion: Motion, values=None) -> np.ndarray:
    """World positions of the ``End Site`` points, shape (n_frames, n_end_sites, 3), file units."""
    skeleton = _require_skeleton(motion)
    world_m, world_p = _world(local_quaternions(motion, values), local_translations(motion, values), skeleton.parents)
    out = np.empty((world_p.shape[0], len(skeleton.end_sites), 3))
    for e, (j, offset) in enumerate(skeleton.end_sites):
        out[:, e] = world_p[:, j] + world_m[:, j] @ np.asarray(offset, dtype=np.float64)
    return out


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """Joint positions with every rotation zero and every offset as declared.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    ndarray of shape (n_joints, 3)
        Offsets accumulated down the hierarchy, file length units.
    """
    pos = np.zeros((skeleton.n_joints, 3))
    for j, p in enumerate(skeleton.parents):
        pos[j] = skeleton.offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos


def bone_lengths(positions, parents) -> np.ndarray:
    """Distance of each joint from its parent.

    Parameters
    ----------
    positions : array_like of shape (n_frames, n_joints, 3)
    parents : array_like of shape (n_joints,), int

    Returns
    -------
    ndarray of shape (n_frames, n_joints)
        In the unit of ``positions``; 0 for roots.
    """
    positions = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents)
    par = np.where(parents < 0, np.arange(len(parents)), parents)
    return np.linalg.norm(positions - positions[:, par], axis=-1)
