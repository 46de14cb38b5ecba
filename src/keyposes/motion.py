"""The lossless containers: :class:`Skeleton` and :class:`Motion`.

A ``Motion`` holds the values exactly as they were in the file (degrees for rotation
channels, file length units for position channels), plus the skeleton that gives them
meaning. Everything derived (unwrapped angles, quaternions, joint positions) is computed by
functions in other modules, never cached here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Skeleton", "Motion", "ROTATION_CHANNELS", "POSITION_CHANNELS"]

ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy in BVH terms.

    Attributes
    ----------
    names : tuple of str, length n_joints
        Joint names in file (depth-first) order; the root is joint 0.
    parents : ndarray of shape (n_joints,), int
        Parent index of each joint, ``-1`` for a root. ``parents[j] < j`` always.
    offsets : ndarray of shape (n_joints, 3), float
        Offset of each joint from its parent in the parent's frame, file length units.
    channels : tuple of tuple of str, length n_joints
        Each joint's channel names in file order, e.g.
        ``("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")``.
        A joint may have none, positions only, rotations only or both, in any order.
    end_sites : tuple of (int, ndarray of shape (3,))
        ``End Site`` entries as (parent joint index, offset), in file order.
    additive_positions : tuple of bool, length n_joints, or ()
        Per joint, whether its position channels are added to its ``OFFSET`` (MakeHuman's
        BVH) rather than replacing it (the usual reading). ``()`` means no joint's are.
        The BVH reader sets it from the file (:func:`keyposes.reference.position_channel_reading`).
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[tuple[int, np.ndarray], ...] = ()
    additive_positions: tuple[bool, ...] = ()

    def __post_init__(self):
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        n = len(self.names)
        if parents.shape != (n,) or offsets.shape != (n, 3) or len(self.channels) != n:
            raise ValueError("names, parents, offsets and channels must have one entry per joint")
        if np.any(parents >= np.arange(n)):
            raise ValueError("every joint's parent must come before it")
        parents.setflags(write=False)
        offsets.setflags(write=False)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "channels", tuple(tuple(c) for c in self.channels))
        additive = tuple(bool(a) for a in self.additive_positions)
        if additive and len(additive) != n:
            raise ValueError("additive_positions must have one entry per joint, or be empty")
        object.__setattr__(self, "additive_positions", additive if any(additive) else ())

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def n_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    def channel_offsets(self) -> np.ndarray:
        """Start column of each joint's channels in a frame row, shape (n_joints + 1,)."""
        return np.concatenate([[0], np.cumsum([len(c) for c in self.channels])]).astype(np.int64)

    def rotation_order(self, joint: int) -> str:
        """The joint's rotation order as its rotation channels appear, e.g. ``"ZYX"``; ``""`` if none.

        BVH channels ``Zrotation Xrotation Yrotation`` mean the local rotation matrix
        ``R = Rz @ Rx @ Ry`` (intrinsic Z, then X, then Y), acting on column vectors.
        """
        return "".join(c[0] for c in self.channels[joint] if c in ROTATION_CHANNELS)

    def rotation_orders(self) -> list[str]:
        """The distinct rotation orders of all joints, in order of first appearance."""
        seen: dict[str, None] = {}
        for j in range(self.n_joints):
            order = self.rotation_order(j)
            if order:
                seen.setdefault(order, None)
        return list(seen)

    def column_names(self) -> tuple[str, ...]:
        """``"Joint.Channel"`` names of all columns, shape (n_channels,)."""
        return tuple(f"{name}.{c}" for name, chans in zip(self.names, self.channels, strict=False) for c in chans)

    def rotation_columns(self) -> np.ndarray:
        """Boolean mask of the rotation columns, shape (n_channels,)."""
        return np.array([c in ROTATION_CHANNELS for chans in self.channels for c in chans], dtype=bool)


@dataclass(frozen=True, eq=False)
class Motion:
    """One clip: values as read, plus what is needed to interpret them.

    Attributes
    ----------
    values : ndarray of shape (n_frames, n_channels), float64
        One row per frame, one column per channel, exactly as in the file: degrees for
        rotation channels, file length units for position channels. For marker data (C3D)
        the columns are ``x, y, z`` of each marker in turn and missing samples are NaN.
    frame_time : float
        Seconds per frame.
    skeleton : Skeleton or None
        ``None`` for marker data.
    channel_names : tuple of str, length n_channels
        ``"Joint.Channel"`` (skeletal data) or ``"Marker.X"`` (marker data).
    source : str or None
        Path the clip was read from.
    format : str
        ``"bvh"``, ``"asfamc"``, ``"c3d"``, ``"fbx"`` or ``"amass"``.
    length_unit : str
        Name of the length unit of position values and offsets (``"cmu"`` = 1/0.45 inch,
        ``"cm"``, ``"m"``, ``"mm"``, ``"in"``, or ``"unknown"``).
    cm_per_unit : float
        Centimetres per file length unit.
    reference_frame : int or None
        Index of a synthetic reference pose (the T-pose CMU converters put first), if one
        was detected.
    markers : tuple of str or None
        Marker names (marker data only), length n_markers; ``values`` has 3 n_markers columns.
    meta : mapping
        Per-format facts worth reporting (e.g. gap counts for C3D, ASF units).
    up_axis : {"y", "z"}
        The file's vertical axis for skeletal data: ``"y"`` (BVH, ASF/AMC) or ``"z"`` (AMASS);
        figures, the report and the exporters turn a ``"z"`` clip to y up. Marker data's up
        axis is found from the markers instead (:func:`keyposes.body.up_axis`).
    positions_known : bool
        ``False`` when the file gives joint rotations but not the bones they move (AMASS read
        without a body model): every offset is then zero, so the joint positions computed
        are the root's path only, and no joint position error is reported.
    """

    values: np.ndarray
    frame_time: float
    skeleton: Skeleton | None = None
    channel_names: tuple[str, ...] = ()
    source: str | None = None
    format: str = "bvh"
    length_unit: str = "unknown"
    cm_per_unit: float = 1.0
    reference_frame: int | None = None
    markers: tuple[str, ...] | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    up_axis: str = "y"
    positions_known: bool = True

    def __post_init__(self):
        if self.up_axis not in ("y", "z"):
            raise ValueError(f"up_axis must be 'y' or 'z', not {self.up_axis!r}")
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim != 2:
            raise ValueError("values must have shape (n_frames, n_channels)")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        if not self.channel_names and self.skeleton is not None:
            object.__setattr__(self, "channel_names", self.skeleton.column_names())
        if self.skeleton is not None and self.skeleton.n_channels != values.shape[1]:
            raise ValueError(f"skeleton declares {self.skeleton.n_channels} channels, values have {values.shape[1]}")

    @property
    def n_frames(self) -> int:
        return self.values.shape[0]

    @property
    def n_channels(self) -> int:
        return self.values.shape[1]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time if self.frame_time > 0 else float("nan")

    @property
    def duration_s(self) -> float:
        return self.n_frames * self.frame_time

    @property
    def n_markers(self) -> int | None:
        return None if self.markers is None else len(self.markers)

    def replace(self, **changes) -> Motion:
        """A copy with some fields changed (e.g. ``values=`` rebuilt values)."""
        return dataclasses.replace(self, **changes)

    def frames(self, start: int, stop: int) -> Motion:
        """The clip cut to frames ``start .. stop - 1`` (a reference frame outside is dropped)."""
        ref = self.reference_frame
        ref = ref - start if ref is not None and start <= ref < stop else None
        return self.replace(values=self.values[start:stop], reference_frame=ref)

    def summary(self) -> dict[str, Any]:
        """What is in the clip, JSON-ready (``keyposes info --json``): format, frames, rate,
        duration (s), joints or markers, channels, rotation orders, length unit and cm per
        unit, the reference frame (file numbering) and the format's own facts."""
        skel = self.skeleton
        return {
            "path": self.source,
            "format": self.format,
            "n_frames": self.n_frames,
            "fps": self.fps,
            "frame_time": self.frame_time,
            "duration_s": self.duration_s,
            "n_joints": None if skel is None else skel.n_joints,
            "n_channels": self.n_channels,
            "rotation_orders": [] if skel is None else skel.rotation_orders(),
            "length_unit": self.length_unit,
            "cm_per_unit": self.cm_per_unit,
            "reference_frame": self.reference_frame,
            "n_markers": self.n_markers,
            "meta": dict(self.meta),
        }
