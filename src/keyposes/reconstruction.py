"""Rebuild a clip from its key frames.

Three rebuilds, one per way a target plays keys (``MODES``):

* ``"slerp"`` (glTF viewers and engines that follow the specification, USD): each joint's
  local rotation slerped between the keys, position channels linearly interpolated.
* ``"nlerp"`` (Blender's quaternion F-curves, Unity's animation curves: every component of
  the quaternion keys blended on its own, then normalised): each joint's local rotation
  ``normalize((1 - a) q_i + a q_j)`` (shorter arc), position channels linearly interpolated.
* ``"euler"`` (targets that interpolate Euler channels, e.g. Blender's Euler F-curves of a BVH
  import): every channel linearly interpolated between the keys around it, rotation channels
  in their unwrapped form, so an angle going 179 -> 181 is not interpolated the long way round
  through 0. This is the paper's rebuild; ``"linear"`` is its older name, the same rebuild.

Rebuilt rotation channels written back into a :class:`Motion` are put in the same turn (and,
for slerp, the same Euler branch) as the original frame's value: the linear rebuild takes
each frame's unwrapping offset off again, so key frames come back exactly as in the file and
in-between values stay within the file's range; the slerp rebuild picks, among the Euler
angles equivalent to its rotation, those nearest to the linear rebuild. A multiple of 360
degrees never changes a pose, so this is only about the numbers looking like the file's.
"""

from __future__ import annotations

import numpy as np

from keyposes.clip import Clip
from keyposes.features import unwrapped_channels
from keyposes.kinematics import _world_block, local_quaternions, local_translations
from keyposes.motion import ROTATION_CHANNELS, Motion, Skeleton
from keyposes.rotations import euler_to_quat, nlerp, quat_to_euler, slerp

__all__ = [
    "MODES",
    "QUATERNION_MODES",
    "check_keys",
    "describe_mode",
    "interpolate",
    "slerp_interpolate",
    "nlerp_interpolate",
    "reconstruct",
    "rebuilt_positions",
]

#: Every rebuild: ``"linear"`` and ``"euler"`` are the same (channels interpolated linearly).
MODES = ("linear", "slerp", "nlerp", "euler")
#: The rebuilds that blend joint rotations as quaternions (the others blend Euler channels).
QUATERNION_MODES = ("slerp", "nlerp")
_BLEND = {"slerp": slerp, "nlerp": nlerp}


def describe_mode(mode: str, *, skeleton: bool = True) -> str:
    """How a rebuild blends between keys, in words (reports and plot titles)."""
    if skeleton and mode == "slerp":
        return "slerp of the joint rotations"
    if skeleton and mode == "nlerp":
        return "nlerp of the joint rotations (each quaternion component blended, then normalised)"
    return "linear interpolation of the channels" if skeleton else "linear interpolation"


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")


def check_keys(keys, n_frames: int) -> np.ndarray:
    """Keys as a validated int64 array: sorted, unique, holding 0 and ``n_frames - 1``.

    Raises
    ------
    ValueError
        Otherwise, saying what is wrong.
    """
    k = np.asarray(keys)
    if k.ndim != 1 or k.size == 0:
        raise ValueError("keys must be a non-empty 1-D array of frame indices")
    if not np.issubdtype(k.dtype, np.integer) and not np.all(np.equal(np.mod(k, 1), 0)):
        raise ValueError("keys must be whole frame indices")
    k = k.astype(np.int64)
    if np.any(np.diff(k) <= 0):
        raise ValueError("keys must be sorted and unique")
    if k[0] != 0 or k[-1] != n_frames - 1:
        raise ValueError(f"keys must hold the first (0) and last ({n_frames - 1}) frame, got {k[0]} .. {k[-1]}")
    return k


def _segments(keys, n_frames):
    """For every frame: the key before it (index into keys), and the weight of the key after."""
    t = np.arange(n_frames)
    seg = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, max(len(keys) - 2, 0))
    if len(keys) == 1:
        return seg, np.zeros(n_frames)
    k0 = keys[seg]
    k1 = keys[seg + 1]
    return seg, (t - k0) / (k1 - k0)


#: Frames per block of the rebuilds: the temporaries of a block stay in cache and the memory
#: beyond the result does not grow with the take (see ``docs/scaling.md``).
BLOCK_FRAMES = 1024


def _blocks(n_frames: int, block: int = BLOCK_FRAMES):
    for start in range(0, n_frames, block):
        yield slice(start, min(start + block, n_frames))


def _lerp_rows(X, keys, seg, a, s, is_key):
    """Rows ``s`` of the linear rebuild, key rows exactly as in ``X``."""
    sg = seg[s]
    w = a[s].reshape((-1,) + (1,) * (X.ndim - 1))
    out = (1.0 - w) * X[keys[sg]] + w * X[keys[np.minimum(sg + 1, len(keys) - 1)]]
    k = is_key[s]
    if k.any():
        out[k] = X[s][k]
    return out


def _slerp_rows(q, keys, seg, a, s, is_key, mode="slerp"):
    """Rows ``s`` of the slerp (or nlerp) rebuild, key rows exactly as in ``q``."""
    sg = seg[s]
    blend = _BLEND[mode]
    out = blend(q[keys[sg]], q[keys[np.minimum(sg + 1, len(keys) - 1)]], a[s].reshape((-1,) + (1,) * (q.ndim - 2)))
    k = is_key[s]
    if k.any():
        out[k] = q[s][k]
    return out


def _key_mask(keys, n_frames):
    mask = np.zeros(n_frames, dtype=bool)
    mask[keys] = True
    return mask


def interpolate(X, keys) -> np.ndarray:
    """Rebuild every row by linear interpolation between the key rows around it.

    Parameters
    ----------
    X : array_like of shape (n_frames, ...)
    keys : array_like of int, shape (n_keys,)
        Sorted, unique row indices holding 0 and ``n_frames - 1``.

    Returns
    -------
    ndarray of the same shape as X
        Key rows exactly as in ``X``. Computed in blocks of :data:`BLOCK_FRAMES` rows (the
        same numbers for every block size), so the memory is the result's.
    """
    X = np.asarray(X, dtype=np.float64)
    keys = check_keys(keys, X.shape[0])
    seg, a = _segments(keys, X.shape[0])
    is_key = _key_mask(keys, X.shape[0])
    out = np.empty_like(X)
    for s in _blocks(X.shape[0]):
        out[s] = _lerp_rows(X, keys, seg, a, s, is_key)
    return out


def slerp_interpolate(q, keys, *, mode: str = "slerp") -> np.ndarray:
    """Rebuild rotations by slerp (or nlerp) between the key rows around each row.

    Parameters
    ----------
    q : array_like of shape (n_frames, ..., 4), (w, x, y, z)
    keys : array_like of int, shape (n_keys,)
    mode : {"slerp", "nlerp"}

    Returns
    -------
    ndarray of the same shape
        Unit quaternions; key rows exactly as in ``q``. Computed in blocks of
        :data:`BLOCK_FRAMES` rows.
    """
    if mode not in QUATERNION_MODES:
        raise ValueError(f"unknown rotation blend {mode!r}; choose one of {', '.join(QUATERNION_MODES)}")
    q = np.asarray(q, dtype=np.float64)
    keys = check_keys(keys, q.shape[0])
    seg, a = _segments(keys, q.shape[0])
    is_key = _key_mask(keys, q.shape[0])
    out = np.empty_like(q)
    for s in _blocks(q.shape[0]):
        out[s] = _slerp_rows(q, keys, seg, a, s, is_key, mode)
    return out


def nlerp_interpolate(q, keys) -> np.ndarray:
    """Rebuild rotations by nlerp between the key rows around each row (see :func:`slerp_interpolate`)."""
    return slerp_interpolate(q, keys, mode="nlerp")


def _restrict_to_channels(q, skeleton: Skeleton) -> np.ndarray:
    """Rotations each joint's rotation channels can hold, shape (n_frames, n_joints, 4).

    A slerp between two rotations of a joint with fewer than three rotation channels (say
    only ``Zrotation Xrotation``) generally leaves the rotations those channels express, so
    it is taken through the joint's Euler angles and back, as writing the rebuilt motion does;
    joints without rotation channels stay the identity.
    """
    q = q.copy()
    for j in range(skeleton.n_joints):
        order = skeleton.rotation_order(j)
        if len(order) < 3:
            q[:, j] = euler_to_quat(quat_to_euler(q[:, j], order), order) if order else [1.0, 0, 0, 0]
    return q


def _linear_values(motion: Motion, keys) -> np.ndarray:
    """Linearly rebuilt channel values, each rotation in its original frame's turn."""
    values = motion.values
    if motion.skeleton is None:
        return interpolate(values, keys)
    U = unwrapped_channels(motion)
    rebuilt = interpolate(U, keys)
    rot = motion.skeleton.rotation_columns()
    turns = np.round((U[:, rot] - values[:, rot]) / 360.0)
    rebuilt[:, rot] -= 360.0 * turns
    rebuilt[keys] = values[keys]
    return rebuilt


def reconstruct(motion: Motion, keys, *, mode: str = "linear") -> Motion:
    """The motion rebuilt from its key frames.

    Parameters
    ----------
    motion : Motion
    keys : array_like of int, shape (n_keys,)
        Sorted, unique row indices into ``motion.values`` holding 0 and ``n_frames - 1``.
    mode : {"linear", "slerp", "nlerp", "euler"}
        ``"euler"`` (= ``"linear"``): unwrapped channels interpolated linearly. ``"slerp"`` /
        ``"nlerp"``: each joint's rotation slerped / nlerped, position channels interpolated
        linearly, rotations written back as Euler angles in each joint's own order. Marker
        data is always interpolated linearly.

    Returns
    -------
    Motion
        Same skeleton, frame time and metadata, new values. Key frames hold the file's values
        exactly; rebuilt rotation values are expressed in the original frame's turn (see the
        module notes).

    Examples
    --------
    >>> import keyposes as kp
    >>> motion = kp.read(kp.sample_path())
    >>> rebuilt = kp.reconstruct(motion, [0, 100, 343], mode="slerp")
    >>> rebuilt.values.shape == motion.values.shape, bool((rebuilt.values[100] == motion.values[100]).all())
    (True, True)
    """
    _check_mode(mode)
    keys = check_keys(keys, motion.n_frames)
    linear = _linear_values(motion, keys)
    if mode not in QUATERNION_MODES or motion.skeleton is None:
        return motion.replace(values=linear)
    skeleton = motion.skeleton
    q = slerp_interpolate(local_quaternions(motion), keys, mode=mode)
    values = linear.copy()
    starts = skeleton.channel_offsets()
    for j in range(skeleton.n_joints):
        cols = [starts[j] + i for i, c in enumerate(skeleton.channels[j]) if c in ROTATION_CHANNELS]
        if cols:
            values[:, cols] = quat_to_euler(q[:, j], skeleton.rotation_order(j), near=linear[:, cols])
    values[keys] = motion.values[keys]
    return motion.replace(values=values)


def _clip_skeleton(clip: Clip) -> tuple[Skeleton, float]:
    skeleton = getattr(clip, "skeleton", None)
    if skeleton is None:
        raise ValueError("this clip carries no skeleton: build it with keyposes.features.make_clip")
    return skeleton, float(getattr(clip, "cm_per_unit", 1.0))


def rebuilt_positions(clip: Clip, keys, *, mode: str = "slerp") -> np.ndarray:
    """Joint positions of the clip rebuilt from its key frames, for errors in space.

    Parameters
    ----------
    clip : Clip
        From :func:`keyposes.features.make_clip`.
    keys : array_like of int, shape (n_keys,)
        Sorted, unique row indices into the clip holding 0 and ``clip.n_frames - 1``.
    mode : {"slerp", "nlerp", "euler", "linear"}
        ``"euler"`` (= ``"linear"``): forward kinematics of the linearly rebuilt (unwrapped)
        channels. ``"slerp"`` / ``"nlerp"``: forward kinematics of slerped / nlerped joint
        rotations and linearly rebuilt position channels (for a joint with fewer than three
        rotation channels, the blended rotation as those channels can express it, so that this
        is the forward kinematics of ``reconstruct(..., mode=mode)``). Marker data: the marker
        positions interpolated linearly.

    Returns
    -------
    ndarray of shape (n_frames, n_joints, 3)
        Centimetres, like ``clip.positions``; key frames equal ``clip.positions``.
    """
    _check_mode(mode)
    keys = check_keys(keys, clip.n_frames)
    if clip.quaternions is None:
        return interpolate(clip.positions, keys)
    skeleton, cm = _clip_skeleton(clip)
    # One block of frames at a time, from the key rows to world positions: no full-length
    # rebuilt channels, quaternions or rotation matrices are held, only the result. Each
    # block goes through the same arithmetic as the whole clip would, so the numbers do not
    # depend on the block size.
    n = clip.n_frames
    seg, a = _segments(keys, n)
    is_key = _key_mask(keys, n)
    # FK needs only the skeleton and the rebuilt channels; the frame time is irrelevant here.
    carrier = Motion(values=np.empty((0, clip.channels.shape[1])), frame_time=1.0, skeleton=skeleton)
    out = np.empty(clip.positions.shape)
    for s in _blocks(n):
        channels = _lerp_rows(clip.channels, keys, seg, a, s, is_key)
        translations = local_translations(carrier, channels)
        if mode not in QUATERNION_MODES:
            q = local_quaternions(carrier, channels)
        else:
            q = _restrict_to_channels(_slerp_rows(clip.quaternions, keys, seg, a, s, is_key, mode), skeleton)
        out[s] = _world_block(q, translations, skeleton.parents)[1].transpose(2, 0, 1) * cm
    out[keys] = clip.positions[keys]
    return out
