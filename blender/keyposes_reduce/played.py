"""What Blender plays from keys, modelled exactly in NumPy, and how far it is from the action.

The add-on's budgets are met where the keys are played, not in a rebuild Blender does not use
(:class:`Channels`, :func:`played_heads`):

* the pose-bone channels sampled at every frame are first made continuous with the library's
  filters: Euler triples by ``keyposes.rotations.euler_filter`` (each frame the nearer of its
  two equivalent triples, then unwrapped: Blender's BVH import wraps at +-180 degrees, and a
  key pair 179 / -179 would be played through 0), quaternions by
  ``keyposes.rotations.make_continuous`` (Blender's BVH import flips signs, and a key pair
  q / -q is played through a zero quaternion);
* linear keys are played per F-curve, so a quaternion bone plays the normalised linear blend
  of its key components (nlerp) and an Euler bone the linear blend of its angles; Bezier keys
  get handles from tangents fitted by least squares to the frames between keys (the library's
  cubic fit, ``keyposes.exporters._tangents``) at one third of each segment, which Blender
  plays as that Hermite cubic;
* then the bones' heads by forward kinematics from the rest matrices, as Blender poses them.

The measures: :func:`max_error_cm` (largest and mean joint distance) and :func:`excess` (the
same in budget units where per-frame budgets lower the budget on some frames).
:func:`slerp_rebuild` is keyposes' own rebuild, kept for comparison with the library.

This module imports no ``bpy`` (NumPy only), so it is tested in the project's own test suite
too (``tests/blender/test_addon_played_model.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "slerp",
    "slerp_rebuild",
    "forward_kinematics",
    "max_error_cm",
    "excess",
    "unwrap_degrees",
    "euler_filter",
    "make_continuous",
    "fit_tangents",
    "euler_matrices",
    "Channels",
    "euler_filter_mode",
    "played_heads",
    "segment_error_cm",
]


def slerp(q0, q1, t) -> np.ndarray:
    """Slerp of (w, x, y, z) unit quaternions along the shorter arc, shape (..., 4)."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    s = np.sin(theta)
    small = s < 1e-8
    safe = np.where(small, 1.0, s)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _quat_matrix(q):
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1).reshape(q.shape[:-1] + (3, 3))


def forward_kinematics(rest_local, parents, rotations, locations, scales=None, *, matrices=None) -> np.ndarray:
    """Heads of the bones from Blender pose-bone channels.

    Parameters
    ----------
    rest_local : array_like of shape (n_bones, 4, 4)
        Each bone's rest matrix relative to its parent's (``parent.matrix_local^-1 @
        bone.matrix_local``; the bone's ``matrix_local`` for a root), armature space.
    parents : array_like of shape (n_bones,), int
        ``-1`` for a root; parents first.
    rotations : array_like of shape (n_frames, n_bones, 4)
        The pose bones' ``matrix_basis`` rotations, (w, x, y, z).
    locations, scales : array_like of shape (n_frames, n_bones, 3)
        The ``matrix_basis`` translations and scales (scales default 1).
    matrices : array_like of shape (n_frames, n_bones, 3, 3), optional
        Rotation matrices instead of ``rotations``.

    Returns
    -------
    ndarray of shape (n_frames, n_bones, 3)
        Heads in armature space (Blender units).
    """
    rot = _quat_matrix(np.asarray(rotations, dtype=np.float64)) if matrices is None else np.array(matrices)
    if scales is not None:
        rot = rot * np.asarray(scales, dtype=np.float64)[..., None, :]
    n_frames, n_bones = rot.shape[:2]
    basis = np.tile(np.eye(4), (n_frames, n_bones, 1, 1))
    basis[..., :3, :3] = rot
    basis[..., :3, 3] = locations
    rest_local = np.asarray(rest_local, dtype=np.float64)
    world = np.empty_like(basis)
    for b, p in enumerate(parents):
        local = rest_local[b] @ basis[:, b]
        world[:, b] = local if p < 0 else world[:, p] @ local
    return world[..., :3, 3]


def slerp_rebuild(values, keys, kind: str) -> np.ndarray:
    """Channels rebuilt from the keys: ``kind="rotation"`` by slerp, otherwise linearly.

    Parameters
    ----------
    values : array_like of shape (n_frames, n_bones, C)
    keys : array_like of int, sorted, first 0 and last n_frames - 1
    kind : {"rotation", "linear"}
    """
    values = np.asarray(values, dtype=np.float64)
    keys = np.asarray(keys, dtype=np.int64)
    t = np.arange(values.shape[0])
    seg = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    a = (t - keys[seg]) / (keys[seg + 1] - keys[seg])
    v0, v1 = values[keys[seg]], values[keys[seg + 1]]
    if kind == "rotation":
        out = slerp(v0, v1, np.broadcast_to(a[:, None], v0.shape[:-1]))
    else:
        out = (1.0 - a)[:, None, None] * v0 + a[:, None, None] * v1
    out[keys] = values[keys]
    return out


def max_error_cm(original_cm, rebuilt_cm, joints=None) -> tuple[float, float]:
    """(largest, mean) joint distance in cm, over the joints given (all by default)."""
    d = np.linalg.norm(np.asarray(rebuilt_cm) - np.asarray(original_cm), axis=-1)
    if joints is not None:
        d = d[:, joints]
    return float(d.max()), float(d.mean())


def excess(original_cm, played_cm, max_error_cm: float, allowance=None) -> float:
    """The largest error in budget units: ``max d`` (cm) without per-frame budgets, else
    ``max(d / allowance) * E``; within the budget exactly when it is at most ``E``.

    Parameters
    ----------
    original_cm, played_cm : ndarray of shape (n_frames, n_joints, 3)
    allowance : ndarray of shape (n_frames, n_joints), optional
        From :meth:`.constraints.Rules.allowance` (the same frames).
    """
    d = np.linalg.norm(np.asarray(played_cm) - np.asarray(original_cm), axis=-1)
    if allowance is None:
        return float(d.max())
    return float((d / allowance).max() * max_error_cm)




def unwrap_degrees(a) -> np.ndarray:
    """``keyposes.rotations.unwrap_degrees``: 360-degree jumps between frames removed (axis 0)."""
    return np.unwrap(np.asarray(a, dtype=np.float64), period=360.0, axis=0)


def euler_filter(angles) -> np.ndarray:
    """``keyposes.rotations.euler_filter``: each frame the nearer of its two equivalent triples
    (``(a + 180, 180 - b, c + 180)`` in the order's letters), then unwrapped.

    Parameters
    ----------
    angles : array_like of shape (n_frames, ..., 3)
        Degrees, in the order's letter order (the middle letter is the one negated).
    """
    a = np.array(angles, dtype=np.float64)
    if a.shape[0] < 2:
        return a
    alt = np.stack([a[..., 0] + 180.0, 180.0 - a[..., 1], a[..., 2] + 180.0], axis=-1)

    def dist(x, y):
        d = x - y
        return np.abs(d - 360.0 * np.round(d / 360.0)).sum(-1)

    switch = dist(alt[1:], a[:-1]) < dist(a[1:], a[:-1])
    use_alt = np.concatenate([np.zeros((1,) + switch.shape[1:], dtype=bool), np.cumsum(switch, axis=0) % 2 == 1])
    return unwrap_degrees(np.where(use_alt[..., None], alt, a))


def make_continuous(q) -> np.ndarray:
    """``keyposes.rotations.make_continuous``: signs flipped so consecutive frames agree (axis 0)."""
    q = np.array(q, dtype=np.float64)
    if q.shape[0] < 2:
        return q
    flips = np.cumsum(np.sum(q[1:] * q[:-1], axis=-1) < 0, axis=0) % 2
    q[1:] *= (1.0 - 2.0 * flips)[..., None]
    return q


def fit_tangents(key_rows, values) -> tuple[np.ndarray, np.ndarray]:
    """``keyposes.exporters._tangents.fit_tangents`` with one-frame steps: least-squares Hermite
    in- and out-slopes (units per frame) of the frames between keys, per segment and component,
    as deviations from the chord (so never a worse fit than the straight line); every segment's
    2 x 2 normal equations from running sums, solved in closed form, as the library does.

    Parameters
    ----------
    key_rows : array_like of int, shape (n_keys,)
    values : array_like of shape (n_frames, n_components)

    Returns
    -------
    in_slopes, out_slopes : ndarray of shape (n_keys, n_components)
    """
    rows = np.asarray(key_rows, dtype=np.int64)
    X = np.asarray(values, dtype=np.float64)
    n = X.shape[0]
    r0, r1 = rows[:-1], rows[1:]
    d = (r1 - r0).astype(np.float64)
    v0, v1 = X[r0], X[r1]
    slope = (v1 - v0) / d[:, None]
    t = np.arange(n)
    seg = np.clip(np.searchsorted(rows, t, side="right") - 1, 0, rows.size - 2)
    s = (t - r0[seg]) / d[seg]
    b0, b1 = d[seg] * (s**3 - 2 * s**2 + s), d[seg] * (s**3 - s**2)
    resid = X - (v0[seg] + s[:, None] * (v1 - v0)[seg])

    def interior_sums(v):
        run = np.zeros((n + 1,) + v.shape[1:])
        np.cumsum(v, axis=0, out=run[1:])
        return run[r1] - run[np.minimum(r0 + 1, r1)]

    a00, a01, a11 = (interior_sums(v) for v in (b0 * b0, b0 * b1, b1 * b1))
    g0, g1 = interior_sums(b0[:, None] * resid), interior_sums(b1[:, None] * resid)
    ridge = 1e-9 * (a00 + a11 + 1e-300)
    a00, a11 = a00 + ridge, a11 + ridge
    inside = (d >= 2)[:, None]
    det = np.where(inside[:, 0], a00 * a11 - a01 * a01, 1.0)[:, None]
    out_t, in_t = np.empty((rows.size, X.shape[1])), np.empty((rows.size, X.shape[1]))
    out_t[:-1] = slope + np.where(inside, (a11[:, None] * g0 - a01[:, None] * g1) / det, 0.0)
    in_t[1:] = slope + np.where(inside, (a00[:, None] * g1 - a01[:, None] * g0) / det, 0.0)
    in_t[0], out_t[-1] = out_t[0], in_t[-1]
    return in_t, out_t


def _rebuild(values, keys, interpolation: str) -> np.ndarray:
    """Each component played from its keys: linear, or the Hermite cubic of the fitted slopes."""
    values = np.asarray(values, dtype=np.float64)
    shape = values.shape
    flat = values.reshape(shape[0], -1)
    keys = np.asarray(keys, dtype=np.int64)
    t = np.arange(shape[0])
    seg = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    d = (keys[seg + 1] - keys[seg]).astype(np.float64)
    s = ((t - keys[seg]) / d)[:, None]
    v0, v1 = flat[keys[seg]], flat[keys[seg + 1]]
    if interpolation == "LINEAR":
        out = (1.0 - s) * v0 + s * v1
    else:
        a, b = fit_tangents(keys, flat)
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        out = h00 * v0 + d[:, None] * h10 * b[seg] + h01 * v1 + d[:, None] * h11 * a[seg + 1]
    out[keys] = flat[keys]
    return out.reshape(shape)


def _axis_matrices(axis: int, angle) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(np.shape(angle) + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[..., axis, axis] = 1.0
    m[..., i, i] = c
    m[..., j, j] = c
    m[..., i, j] = -s
    m[..., j, i] = s
    return m


def euler_matrices(angles, mode: str) -> np.ndarray:
    """Blender's Euler rotation: ``mode="XYZ"`` turns about X first, then Y, then Z
    (``R = Rz Ry Rx``), angles in radians as ``rotation_euler`` holds them (x, y, z).

    Parameters
    ----------
    angles : array_like of shape (..., 3)
    mode : str
        One of ``XYZ XZY YXZ YZX ZXY ZYX``.

    Returns
    -------
    ndarray of shape (..., 3, 3)
    """
    a = np.asarray(angles, dtype=np.float64)
    m = None
    for letter in mode:
        axis = "XYZ".index(letter)
        r = _axis_matrices(axis, a[..., axis])
        m = r if m is None else r @ m
    return m


def euler_filter_mode(angles_rad, mode: str) -> np.ndarray:
    """:func:`euler_filter` on Blender ``rotation_euler`` values (radians, x y z) of ``mode``."""
    order = ["XYZ".index(c) for c in mode]
    a = np.degrees(np.asarray(angles_rad, dtype=np.float64))[..., order]
    out = np.empty_like(a)
    out[..., order] = euler_filter(a)
    return np.radians(out)


class Channels:
    """Pose-bone channels of every frame, made continuous, as they will be keyed.

    Parameters
    ----------
    modes : sequence of str, length n_bones
        Each pose bone's ``rotation_mode`` (``QUATERNION`` or an Euler order).
    locations, scales : array_like of shape (n_frames, n_bones, 3)
    quaternions : array_like of shape (n_frames, n_bones, 4)
        ``rotation_quaternion`` (w x y z; used for ``QUATERNION`` bones).
    eulers : array_like of shape (n_frames, n_bones, 3)
        ``rotation_euler`` (radians; used for Euler bones).
    full_rotation : array_like of shape (n_bones,), bool
        Whether every rotation component of the bone is animated (the filters change all of
        them; a bone with some components static is only unwrapped, as the library does for
        joints with fewer than three rotation channels).
    """

    def __init__(self, modes, locations, scales, quaternions, eulers, full_rotation):
        self.modes = list(modes)
        self.locations = np.asarray(locations, dtype=np.float64)
        self.scales = np.asarray(scales, dtype=np.float64)
        q = np.array(quaternions, dtype=np.float64)
        e = np.array(eulers, dtype=np.float64)
        bad = sorted({m for m in self.modes if m != "QUATERNION" and len(m) != 3})
        if bad:
            raise ValueError(f"rotation mode {bad[0]} is not supported (use quaternion or an Euler order)")
        for b, mode in enumerate(self.modes):
            if mode == "QUATERNION":
                if full_rotation[b]:
                    q[:, b] = make_continuous(q[:, b])
            elif full_rotation[b]:
                e[:, b] = euler_filter_mode(e[:, b], mode)
            else:
                e[:, b] = np.radians(unwrap_degrees(np.degrees(e[:, b])))
        self.quaternions, self.eulers = q, e

    def span(self, a: int, b: int) -> Channels:
        """The frames ``a .. b`` (already continuous: not filtered again)."""
        out = Channels.__new__(Channels)
        out.modes = self.modes
        out.locations, out.scales = self.locations[a:b + 1], self.scales[a:b + 1]
        out.quaternions, out.eulers = self.quaternions[a:b + 1], self.eulers[a:b + 1]
        return out

    def rotation_matrices(self, q, e) -> np.ndarray:
        """(n_frames, n_bones, 3, 3) from (possibly unnormalised) quaternions and Euler angles."""
        out = np.empty(q.shape[:2] + (3, 3))
        for mode in set(self.modes):
            cols = [b for b, m in enumerate(self.modes) if m == mode]
            if mode == "QUATERNION":
                qq = q[:, cols]
                out[:, cols] = _quat_matrix(qq / np.linalg.norm(qq, axis=-1, keepdims=True))
            else:
                out[:, cols] = euler_matrices(e[:, cols], mode)
        return out


def played_heads(ch: Channels, rest_local, parents, keys, interpolation: str = "LINEAR") -> np.ndarray:
    """The bones' heads as Blender plays the channels keyed at ``keys`` (rows).

    Parameters
    ----------
    ch : Channels
    rest_local, parents : as :func:`forward_kinematics`
    keys : array_like of int, sorted, first 0 and last n_frames - 1
    interpolation : {"LINEAR", "BEZIER"}

    Returns
    -------
    ndarray of shape (n_frames, n_bones, 3)
        Armature space, Blender units.
    """
    q = _rebuild(ch.quaternions, keys, interpolation)
    e = _rebuild(ch.eulers, keys, interpolation)
    loc = _rebuild(ch.locations, keys, interpolation)
    scl = _rebuild(ch.scales, keys, interpolation)
    return forward_kinematics(rest_local, parents, None, loc, scl, matrices=ch.rotation_matrices(q, e))


def segment_error_cm(ch: Channels, rest_local, parents, heads_cm, cm, joints, a: int, b: int,
                     interpolation: str = "LINEAR", *, allowance=None, max_error_cm: float = 1.0) -> float:
    """The largest joint error (cm) Blender plays between keys ``a < b`` (rows), those two keys
    alone: a segment's frames depend on its two key values (and, for Bezier, on the tangents
    fitted to the frames inside it) only. With ``allowance`` (shape (n_frames, n_joints), every
    frame) the :func:`excess` over ``max_error_cm`` instead."""
    if b - a < 2:
        return 0.0
    played = played_heads(ch.span(a, b), rest_local, parents, [0, b - a], interpolation)
    return excess(heads_cm[a:b + 1, joints], played[:, joints] * cm, max_error_cm,
                  None if allowance is None else allowance[a:b + 1])
