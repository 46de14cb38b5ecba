"""From ufbx's evaluated node transforms to a BVH-style skeleton and channel values (pure NumPy).

FBX's local transform (translation, pre-rotation, rotation in its order, post-rotation,
rotation and scaling pivots and offsets, scale, inheritance) cannot be held by a BVH-style
skeleton (an offset and Euler channels per joint). ufbx folds the chain into one
translation, rotation and scale per node and frame (``ufbx_transform``); this module
composes those into world matrices, removes scale, and takes each joint's rotation and
translation relative to its parent joint, which keyposes' forward kinematics composes back
to the same world joint positions:

* joints = the nodes with a bone attribute (FBX ``LimbNode``/``Root``); a joint's parent is
  its nearest bone ancestor; non-bone ancestors (an armature object, a scaled root, the
  scene's axis node) act through the world matrices;
* a root joint carries its world position and rotation (after the axis conversion);
* a child joint's local rotation is ``R_parent^T R_joint`` and its translation
  ``R_parent^T (p_joint - p_parent)``, with scale removed (polar part of each world matrix);
* Euler angles in the node's own rotation order (FBX ``eEulerXYZ`` means ``R = Rz Ry Rx``,
  BVH's ``Zrotation Yrotation Xrotation``), unwrapped along time;
* position channels on the roots and on every joint whose translation moves by more than
  ``MOVING_CM``; the others keep a fixed offset.
"""

from __future__ import annotations

import numpy as np

from keyposes.rotations import matrix_to_quat, quat_to_euler, quat_to_matrix, slerp, unwrap_degrees

__all__ = [
    "bones_needed",
    "sample_local",
    "world_matrices",
    "skeleton_channels",
    "axis_matrix",
    "MOVING_CM",
    "BVH_ORDERS",
]

# ufbx_rotation_order: XYZ, XZY, YZX, YXZ, ZXY, ZYX, SPHERIC -> BVH channel order (reversed letters)
BVH_ORDERS = ("ZYX", "YZX", "XZY", "ZXY", "YXZ", "XYZ", "ZYX")
# A joint whose translation moves by more than this many cm gets position channels. The
# values come from float32 curves composed through world matrices, so a fixed bone shows
# noise of about 1e-5 cm; 1e-4 cm keeps every fixed bone fixed and costs less than that.
MOVING_CM = 1e-4
INHERIT_IGNORE_PARENT_SCALE = 1


def bones_needed(parents: np.ndarray, bone: np.ndarray) -> np.ndarray:
    """Which nodes the skeleton's world transforms depend on: the bones and their ancestors,
    bool (n_nodes,)."""
    keep = np.asarray(bone, dtype=bool).copy()
    for j in np.flatnonzero(keep):
        p = parents[j]
        while p >= 0 and not keep[p]:
            keep[p] = True
            p = parents[p]
    return keep


def _sample(times: np.ndarray, values: np.ndarray, at: np.ndarray, rotation: bool) -> np.ndarray:
    """Keys ``(times, values)`` evaluated at ``at``: linear between keys (slerp for rotations,
    as ufbx evaluates its baked keys), held before the first and after the last."""
    if rotation:
        values = values[:, [3, 0, 1, 2]]  # ufbx's (x, y, z, w) -> keyposes' (w, x, y, z)
    if len(times) == 1:
        return np.broadcast_to(values[0], (len(at), values.shape[1])).copy()
    hi = np.clip(np.searchsorted(times, at, side="right"), 1, len(times) - 1)
    lo = hi - 1
    span = times[hi] - times[lo]
    w = np.clip(np.where(span > 0, (at - times[lo]) / np.where(span > 0, span, 1.0), 1.0), 0.0, 1.0)
    if not rotation:
        return values[lo] + (values[hi] - values[lo]) * w[:, None]
    return slerp(values[lo], values[hi], w)


def sample_local(scene: dict, times: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local translation, rotation and scale of ``nodes`` at ``times``.

    Returns
    -------
    t, q, s : ndarrays of shape (n_frames, len(nodes), 3), (..., 4) as (w, x, y, z), (..., 3)
        File units; nodes the take does not animate keep their rest transform.
    """
    f, k = len(times), len(nodes)
    t = np.empty((f, k, 3))
    q = np.empty((f, k, 4))
    s = np.empty((f, k, 3))
    baked = scene["baked"]
    for col, n in enumerate(nodes):
        if n in baked:
            (tt, tv), (rt, rv), (st, sv) = baked[n]
            t[:, col] = _sample(tt, tv, times, False)
            q[:, col] = _sample(rt, rv, times, True)
            s[:, col] = _sample(st, sv, times, False)
        else:
            t[:, col] = scene["rest_t"][n]
            q[:, col] = scene["rest_q"][n][[3, 0, 1, 2]]
            s[:, col] = scene["rest_s"][n]
    return t, q, s


def world_matrices(parents: np.ndarray, inherit: np.ndarray, t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """World matrices of nodes listed parents-first, shape (n_frames, n_nodes, 3, 4).

    ``parents`` index into the same list (-1: the scene root). A node that ignores its
    parent's scale (Maya's segment scale compensation, ufbx ``IGNORE_PARENT_SCALE``) is
    composed with its parent's world matrix stripped of the parent's own local scale.
    """
    f, n = t.shape[:2]
    local = np.empty((f, n, 3, 4))
    local[..., :3] = quat_to_matrix(q) * s[..., None, :]
    local[..., 3] = t
    world = np.empty_like(local)
    for j in range(n):
        p = parents[j]
        if p < 0:
            world[:, j] = local[:, j]
            continue
        rot = world[:, p, :, :3]
        if inherit[j] == INHERIT_IGNORE_PARENT_SCALE:
            rot = rot / s[:, p, None, :]
        world[:, j, :, :3] = rot @ local[:, j, :, :3]
        world[:, j, :, 3] = np.einsum("fij,fj->fi", rot, local[:, j, :, 3]) + world[:, p, :, 3]
    return world


def axis_matrix(up: int, up_sign: int, front: int, front_sign: int, coord: int, coord_sign: int) -> np.ndarray:
    """The change of basis from a file's axes to keyposes' (X right, Y up, Z front), (3, 3).

    Row ``i`` is the file's direction that becomes axis ``i``. An FBX file states its up, front
    and coordinate (right) axes by index (0 X, 1 Y, 2 Z) and sign; a set that is not three
    different axes raises ``ValueError``. The result is orthogonal; it may be a reflection
    (a left-handed file), which :func:`skeleton_channels` applies as ``A R A^T`` so that every
    rotation stays proper.
    """
    if sorted((up, front, coord)) != [0, 1, 2]:
        raise ValueError(f"the axes (up {up}, front {front}, coord {coord}) are not three different axes")
    a = np.zeros((3, 3))
    a[0, coord] = 1.0 if coord_sign >= 0 else -1.0
    a[1, up] = 1.0 if up_sign >= 0 else -1.0
    a[2, front] = 1.0 if front_sign >= 0 else -1.0
    return a


def _polar(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation part of (..., 3, 3) matrices (the closest rotation) and each one's scale spread
    (the largest ratio of its singular values; 1 for uniform scale).

    A rotation times a scale along its own axes (every FBX node without shear) has orthogonal
    columns: normalising them gives the rotation, and the column norms are the singular values.
    The SVD is taken only for matrices where that fails (shear from a non-uniformly scaled parent)."""
    norms = np.linalg.norm(m, axis=-2)  # (..., 3) column lengths
    r = m / np.where(norms > 0, norms, 1.0)[..., None, :]
    gram = np.swapaxes(r, -1, -2) @ r
    spread = norms.max(-1) / np.maximum(norms.min(-1), 1e-300)
    bad = (np.abs(gram - np.eye(3)).max(axis=(-1, -2)) > 1e-9) | (np.linalg.det(r) < 0)
    if np.any(bad):
        u, sv, vt = np.linalg.svd(m[bad])
        rb = u @ vt
        flip = np.linalg.det(rb) < 0  # a mirrored node: keep a proper rotation, the sign goes to scale
        if np.any(flip):
            u[flip, :, 2] *= -1
            rb = u @ vt
        r = r.copy()
        r[bad] = rb
        spread = spread.copy()
        spread[bad] = sv[..., 0] / np.maximum(sv[..., 2], 1e-300)
    return r, spread


def skeleton_channels(
    world: np.ndarray,
    joint_parents: np.ndarray,
    orders: list[str],
    axes: np.ndarray,
    cm_per_unit: float,
    rest_world: np.ndarray | None = None,
):
    """Channels of a BVH-style skeleton that reproduce ``world``'s joint positions.

    Parameters
    ----------
    world : ndarray of shape (n_frames, n_joints, 3, 4)
        World matrices of the joints, file units.
    joint_parents : ndarray of shape (n_joints,), int
        Parent joint of each joint (-1: a root), parents first.
    orders : list of str
        BVH rotation order of each joint (e.g. ``"ZYX"``).
    axes : ndarray of shape (3, 3)
        :func:`axis_matrix` of the file.
    cm_per_unit : float
        Centimetres per file unit (for :data:`MOVING_CM`).
    rest_world : ndarray of shape (n_joints, 3, 4), optional
        The rest pose; fixed offsets that equal it within the tolerance are taken from it.

    Returns
    -------
    offsets : ndarray (n_joints, 3)
    channels : list of tuple of str
    values : ndarray (n_frames, n_channels), degrees and file units
    max_scale_spread : float
        The largest non-uniform scale seen on a joint (1: none).
    """
    f, n = world.shape[:2]
    rot, spread = _polar(world[..., :3])
    rot = axes @ rot @ axes.T
    pos = np.einsum("ij,fkj->fki", axes, world[..., 3])
    local_t = np.empty((f, n, 3))
    local_q = np.empty((f, n, 4))
    for j in range(n):
        p = joint_parents[j]
        if p < 0:
            local_t[:, j] = pos[:, j]
            local_r = rot[:, j]
        else:
            rp_t = np.swapaxes(rot[:, p], -1, -2)
            local_t[:, j] = np.einsum("fij,fj->fi", rp_t, pos[:, j] - pos[:, p])
            local_r = rp_t @ rot[:, j]
        local_q[:, j] = matrix_to_quat(local_r)
    rest_t = None
    if rest_world is not None:
        rr, _ = _polar(rest_world[None, :, :, :3])
        rr = axes @ rr[0] @ axes.T
        rp = rest_world[:, :, 3] @ axes.T
        rest_t = np.empty((n, 3))
        for j in range(n):
            p = joint_parents[j]
            rest_t[j] = rp[j] if p < 0 else rr[p].T @ (rp[j] - rp[p])
    tol = MOVING_CM / cm_per_unit
    offsets = np.empty((n, 3))
    channels: list[tuple[str, ...]] = []
    columns: list[np.ndarray] = []
    for j in range(n):
        moving = np.ptp(local_t[:, j], axis=0).max() > tol
        # the rest pose's offset where the take keeps it (or the joint has position channels)
        if rest_t is not None and (moving or joint_parents[j] < 0 or np.abs(local_t[:, j] - rest_t[j]).max() <= tol):
            offsets[j] = rest_t[j]
        else:
            offsets[j] = local_t[0, j]
        chans: list[str] = []
        if joint_parents[j] < 0 or moving:
            chans += ["Xposition", "Yposition", "Zposition"]
            columns.append(local_t[:, j])
        order = orders[j]
        euler = unwrap_degrees(quat_to_euler(local_q[:, j], order))
        chans += [f"{c}rotation" for c in order]
        columns.append(euler)
        channels.append(tuple(chans))
    values = np.concatenate(columns, axis=1) if columns else np.zeros((f, 0))
    return offsets, channels, values, float(spread.max()) if spread.size else 1.0
