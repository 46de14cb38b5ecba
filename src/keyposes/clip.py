"""The arrays that embeddings, selectors and error measures work on.

A :class:`Clip` is derived from a :class:`~keyposes.motion.Motion` once (by
:func:`keyposes.features.make_clip`) for the frames used, so that every selector sees the
same inputs. Frame indices inside a ``Clip`` run from 0 to ``n_frames - 1``; add ``start``
to get indices into the file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keyposes.motion import Skeleton

__all__ = ["FEATURES", "NO_POSITIONS", "Clip"]

FEATURES = ("channels", "positions", "quaternions")
#: The one line said wherever joint positions are needed and a clip has none.
NO_POSITIONS = (
    "joint positions unavailable: the file has no bone lengths (AMASS: give the body model with --body-model)"
)


@dataclass(frozen=True, eq=False)
class Clip:
    """Per-frame arrays of the frames used.

    Attributes
    ----------
    channels : ndarray of shape (n_frames, n_channels)
        The file's channels, rotation channels unwrapped over time (degrees, so a
        179 -> -179 step becomes 179 -> 181), position channels in file units.
    rotation_columns : ndarray of shape (n_channels,), bool
        Which columns of ``channels`` are angles in degrees.
    positions : ndarray of shape (n_frames, n_joints, 3)
        World joint positions (markers, for marker data), centimetres.
    quaternions : ndarray of shape (n_frames, n_joints, 4) or None
        Local joint rotations (w, x, y, z), sign-continuous over time; ``None`` for marker data.
    joint_names : tuple of str, length n_joints
    fps : float
        Frames per second.
    start : int
        Index in the file of this clip's frame 0.
    skeleton : Skeleton or None
        The hierarchy the channels drive (``None`` for marker data): needed to rebuild joint
        positions from rebuilt channels.
    cm_per_unit : float
        Centimetres per file length unit of the position channels and offsets.
    positions_known : bool
        ``False`` when the bones have no lengths (AMASS without a body model): ``positions``
        then holds the root's path for every joint, and no joint position error is measured.
    up_axis : {"y", "z"}
        The vertical axis of ``positions`` for skeletal data (``Motion.up_axis``).
    unseen : tuple of str
        Marker data: the markers of the file with no sample in these frames, left out of
        every array here (so of every error); empty for skeletal data.
    """

    channels: np.ndarray
    rotation_columns: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray | None
    joint_names: tuple[str, ...]
    fps: float
    start: int = 0
    skeleton: Skeleton | None = None
    cm_per_unit: float = 1.0
    positions_known: bool = True
    up_axis: str = "y"
    unseen: tuple[str, ...] = ()

    @property
    def n_frames(self) -> int:
        return self.channels.shape[0]

    def feature_matrix(self, features: str = "channels") -> np.ndarray:
        """The matrix to embed, shape (n_frames, n_features).

        ``"channels"``: :attr:`channels` as they are (the paper's choice, 96 columns for CMU).
        ``"positions"``: joint positions relative to the root, then the root path, in cm
        (3 n_joints columns). ``"quaternions"``: the joint quaternions (4 n_joints columns).
        """
        if features == "channels":
            return self.channels
        if features == "positions":
            if not self.positions_known:
                raise ValueError(NO_POSITIONS)
            root = self.positions[:, :1, :]
            rel = self.positions[:, 1:, :] - root
            return np.concatenate([rel.reshape(self.n_frames, -1), root[:, 0, :]], axis=1)
        if features == "quaternions":
            if self.quaternions is None:
                raise ValueError("marker data has no joint rotations: use features 'positions'")
            return self.quaternions.reshape(self.n_frames, -1)
        raise ValueError(f"unknown features {features!r}; choose one of {', '.join(FEATURES)}")
