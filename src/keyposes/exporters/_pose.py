"""The key poses every exporter writes, and how an engine plays them back.

Keys are **file frame indices** (rows of ``motion.values``), sorted and unique, at least two.
The export covers the time span they span: frame ``keys[0]`` is time 0 and frame ``k`` is at
``(k - keys[0]) * frame_time`` seconds. A converter's T-pose that the extraction left out is
therefore simply not in the exported span when the first key is frame 1.

Lengths are converted to metres (glTF's unit, and the USD stage's ``metersPerUnit = 1``) from
the clip's detected ``cm_per_unit``. Axes are kept as in the file: BVH is conventionally
right-handed and Y-up, as glTF is; a clip that records another up axis (AMASS: Z up) is
turned to y up by :func:`keyposes.exporters.export` before it gets here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from keyposes.errors import SettingsError
from keyposes.kinematics import forward_kinematics, local_quaternions, local_translations
from keyposes.motion import POSITION_CHANNELS, ROTATION_CHANNELS, Motion
from keyposes.rotations import make_continuous, nlerp, quat_normalize, slerp
from keyposes.storage import INTERPOLATIONS

__all__ = ["INTERPOLATIONS", "KeyPoses", "MarkerKeys", "check_file_keys", "key_poses", "marker_keys", "safe_names"]


def check_file_keys(keys, n_frames: int) -> np.ndarray:
    """Keys as a sorted, unique int64 array of file frame indices, at least two.

    Raises
    ------
    ValueError
        Saying what is wrong.
    """
    k = np.asarray(keys)
    if k.ndim != 1 or k.size < 2:
        raise SettingsError("export needs at least two keys (a 1-D list of file frame indices)")
    if not np.issubdtype(k.dtype, np.integer) and (not np.all(np.isfinite(k)) or not np.all(np.equal(np.mod(k, 1), 0))):
        raise SettingsError("keys must be whole frame indices")
    k = k.astype(np.int64)
    if np.any(np.diff(k) <= 0):
        raise SettingsError("keys must be sorted and unique")
    if k[0] < 0 or k[-1] >= n_frames:
        raise SettingsError(f"keys must be file frame indices 0 .. {n_frames - 1}, got {k[0]} .. {k[-1]}")
    return k


_UNSAFE = re.compile(r"[\x00-\x1f\x7f]+")


def safe_names(names, *, fallback: str = "joint", identifier: bool = False) -> tuple[str, ...]:
    """Names kept as far as possible, made non-empty, printable and unique.

    Parameters
    ----------
    names : sequence of str
    fallback : str
        Stem for empty names (``fallback3`` for the fourth entry).
    identifier : bool
        Also restrict to ``[A-Za-z0-9_]`` not starting with a digit (USD prim and joint
        tokens need this; glTF allows any string).

    Returns
    -------
    tuple of str
        Same length; a repeated name gets ``_2``, ``_3``, ... in order of appearance.
    """
    out: list[str] = []
    seen: set[str] = set()
    for i, name in enumerate(names):
        s = _UNSAFE.sub("_", str(name)).strip()
        if identifier:
            s = re.sub(r"[^A-Za-z0-9_]", "_", s)
            if s and s[0].isdigit():
                s = "_" + s
        if not s:
            s = f"{fallback}{i}"
        base, n = s, 2
        while s in seen:
            s = f"{base}_{n}"
            n += 1
        seen.add(s)
        out.append(s)
    return tuple(out)


@dataclass(frozen=True, eq=False)
class KeyPoses:
    """A skeletal clip's key poses, plus the frames between them (for tangent fits and checks).

    Attributes
    ----------
    keys : ndarray of shape (n_keys,), int64
        File frame indices.
    times : ndarray of shape (n_keys,)
        Seconds from the first key.
    frame_time : float
        Seconds per frame.
    names : tuple of str, length n_joints
        Joint names made safe by :func:`safe_names`.
    parents : ndarray of shape (n_joints,), int
    rest_translations : ndarray of shape (n_joints, 3)
        Each joint's ``OFFSET`` from its parent, metres.
    end_sites : tuple of (int, ndarray of shape (3,))
        (parent joint, offset in metres) of every ``End Site``.
    rotates, translates : ndarray of shape (n_joints,), bool
        Whether the joint has rotation / position channels (is animated in rotation /
        translation).
    frame_rotations : ndarray of shape (n_span, n_joints, 4), (w, x, y, z)
        Local rotation of every frame ``keys[0] .. keys[-1]``, each frame's sign chosen nearest
        to the key poses around it (so that a fit in quaternion components is meaningful).
    frame_translations : ndarray of shape (n_span, n_joints, 3)
        Local translation of every frame of the span, metres.
    rotations : ndarray of shape (n_keys, n_joints, 4), (w, x, y, z)
        The key rotations, sign-continuous from key to key, so that slerp between
        consecutive keys is the short way (as keyposes' rebuild takes it).
    translations : ndarray of shape (n_keys, n_joints, 3)
        The key translations, metres.
    """

    keys: np.ndarray
    times: np.ndarray
    frame_time: float
    names: tuple[str, ...]
    parents: np.ndarray
    rest_translations: np.ndarray
    end_sites: tuple[tuple[int, np.ndarray], ...]
    rotates: np.ndarray
    translates: np.ndarray
    frame_rotations: np.ndarray
    frame_translations: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray

    @property
    def n_span(self) -> int:
        return int(self.keys[-1] - self.keys[0] + 1)

    @property
    def key_rows(self) -> np.ndarray:
        """The keys as rows of the span arrays, shape (n_keys,)."""
        return self.keys - self.keys[0]

    @property
    def values_per_key(self) -> int:
        """Animated components at each key: 4 per rotating joint, 3 per translating joint."""
        return int(4 * np.count_nonzero(self.rotates) + 3 * np.count_nonzero(self.translates))

    def play_linear(self, blend: str = "slerp") -> tuple[np.ndarray, np.ndarray]:
        """Rotations slerped (or nlerped) and translations lerped at every frame of the span.

        Parameters
        ----------
        blend : {"slerp", "nlerp"}
            ``"nlerp"``: what Blender's quaternion F-curves play (each component linear, then
            normalised).

        Returns
        -------
        rotations : ndarray of shape (n_span, n_joints, 4)
        translations : ndarray of shape (n_span, n_joints, 3)
            What a glTF ``LINEAR`` sampler (and USD's linear time-sample interpolation)
            plays; the same as :func:`keyposes.reconstruction.reconstruct` with
            ``mode=blend`` for joints with three rotation channels or none.
        """
        seg, a = segments(self.key_rows, self.n_span)
        q = {"slerp": slerp, "nlerp": nlerp}[blend](self.rotations[seg], self.rotations[seg + 1], a[:, None])
        t0, t1 = self.translations[seg], self.translations[seg + 1]
        t = (1.0 - a)[:, None, None] * t0 + a[:, None, None] * t1
        return q, t

    def positions_cm(self, rotations, translations) -> np.ndarray:
        """World joint positions of local poses, shape (n_frames, n_joints, 3), centimetres."""
        return forward_kinematics(quat_normalize(rotations), translations, self.parents) * 100.0


@dataclass(frozen=True, eq=False)
class MarkerKeys:
    """A marker clip's key positions (C3D: no skeleton, points only).

    Attributes
    ----------
    keys, times, frame_time : as in :class:`KeyPoses`
    names : tuple of str, length n_markers
    positions : ndarray of shape (n_keys, n_markers, 3)
        Metres, gaps filled over time as keyposes fills them before measuring.
    frame_positions : ndarray of shape (n_span, n_markers, 3)
        Every frame of the span, metres, gaps filled.
    present : ndarray of shape (n_markers,), bool
        False for a marker with no sample at all in the file (it is written without animation).
    """

    keys: np.ndarray
    times: np.ndarray
    frame_time: float
    names: tuple[str, ...]
    positions: np.ndarray
    frame_positions: np.ndarray
    present: np.ndarray

    @property
    def values_per_key(self) -> int:
        """Animated components at each key: 3 per marker with samples."""
        return int(3 * np.count_nonzero(self.present))


def segments(key_rows, n_span: int) -> tuple[np.ndarray, np.ndarray]:
    """For every frame of the span, the key before it (index into keys) and the weight of the next."""
    key_rows = np.asarray(key_rows)
    t = np.arange(n_span)
    seg = np.clip(np.searchsorted(key_rows, t, side="right") - 1, 0, len(key_rows) - 2)
    k0, k1 = key_rows[seg], key_rows[seg + 1]
    return seg, (t - k0) / (k1 - k0)


def _align_to(frames, reference):
    """``frames`` with each quaternion's sign chosen to agree with ``reference`` (same shape)."""
    dot = np.sum(frames * reference, axis=-1, keepdims=True)
    return np.where(dot < 0, -frames, frames)


def key_poses(motion: Motion, keys) -> KeyPoses:
    """The key poses of a skeletal clip, in metres.

    Parameters
    ----------
    motion : Motion
        With a skeleton.
    keys : array_like of int, shape (n_keys,)
        File frame indices, sorted, unique, at least two.

    Returns
    -------
    KeyPoses

    Raises
    ------
    ValueError
        For marker data or bad keys.
    """
    if motion.skeleton is None:
        raise SettingsError("this clip has no skeleton (marker data)")
    keys = check_file_keys(keys, motion.n_frames)
    skel = motion.skeleton
    m_per_unit = motion.cm_per_unit / 100.0
    span = motion.frames(int(keys[0]), int(keys[-1]) + 1)
    rows = keys - keys[0]
    q = local_quaternions(span)
    t = local_translations(span) * m_per_unit
    key_q = make_continuous(q[rows])
    # each frame in the hemisphere of its segment's (normalised) linear blend of the keys
    seg, a = segments(rows, span.n_frames)
    blend = (1.0 - a)[:, None, None] * key_q[seg] + a[:, None, None] * key_q[seg + 1]
    frame_q = _align_to(q, blend)
    frame_q[rows] = key_q
    return KeyPoses(
        keys=keys,
        times=rows * motion.frame_time,
        frame_time=float(motion.frame_time),
        names=safe_names(skel.names),
        parents=np.asarray(skel.parents),
        rest_translations=np.asarray(skel.offsets) * m_per_unit,
        end_sites=tuple((int(j), np.asarray(o, dtype=np.float64) * m_per_unit) for j, o in skel.end_sites),
        rotates=np.array([any(c in ROTATION_CHANNELS for c in ch) for ch in skel.channels]),
        translates=np.array([any(c in POSITION_CHANNELS for c in ch) for ch in skel.channels]),
        frame_rotations=frame_q,
        frame_translations=t,
        rotations=key_q,
        translations=t[rows],
    )


def marker_keys(motion: Motion, keys) -> MarkerKeys:
    """The key positions of a marker clip, in metres (gaps filled as keyposes measures them)."""
    from keyposes.features import fill_gaps

    keys = check_file_keys(keys, motion.n_frames)
    span = motion.frames(int(keys[0]), int(keys[-1]) + 1)
    values = fill_gaps(span.values) * (motion.cm_per_unit / 100.0)
    p = values.reshape(values.shape[0], -1, 3)
    present = np.asarray(np.isfinite(p).all(axis=(0, 2)))
    p = np.where(np.isfinite(p), p, 0.0)
    rows = keys - keys[0]
    names = motion.markers if motion.markers is not None else [f"marker{i}" for i in range(p.shape[1])]
    return MarkerKeys(
        keys=keys,
        times=rows * motion.frame_time,
        frame_time=float(motion.frame_time),
        names=safe_names(names, fallback="marker"),
        positions=p[rows],
        frame_positions=p,
        present=present,
    )
