"""Foot contacts, jump apexes and holds of a clip, from world joint positions (pure NumPy).

A foot joint (the ankle and the toe of each leg, found from the body parts of
:func:`keyposes.selection.optimal.joint_groups.joint_groups`, so CMU's ``LeftFoot``/``LeftToeBase``,
Daz's ``lFoot``, 3ds Max's ``LeftAnkle``/``LeftToe``, Bandai Namco's ``Foot_L``/``Toes_L`` and
the ASF's ``lfoot``/``ltoes`` all work; for marker data, markers labelled like a foot, ankle,
heel or toe) is **in contact** at a frame when

* its height above the floor, less its own clearance (how high the joint sits when its foot
  rests: about 8 cm for an ankle, 0-2 cm for a toe), is under ``height_cm`` (5 cm), and
* its horizontal speed is under ``speed_m_s`` (0.5 m/s): the thresholds of the GMD
  evaluation (``calculate_skating_ratio``, korrawe/guided-motion-diffusion,
  ``data_loaders/humanml/utils/metrics.py``),

with hysteresis as runtime foot locking does: a joint locks when both hold, and stays locked
until it rises above ``height_cm``, moves faster than ``2 speed_m_s``, or drifts more than
``release_drift_cm`` (20 cm) horizontally from where it locked. Spans shorter than
``min_span`` frames (3) are dropped. Speeds are central differences times the frame rate and
every position is in cm, so the thresholds mean the same at any frame rate and file unit.

The floor is one height per clip: the ``FLOOR_PERCENTILE`` (5th) percentile over the frames of
the lowest foot joint of each frame, along the up axis (y for skeleton files, whose formats
fix it; for marker data the axis :func:`keyposes.body.up_axis` finds). A joint's clearance is
its own 5th percentile height less the same percentile of the lowest foot joint (a property of
the skeleton, independent of the floor), so that ``floor_cm=`` moves every height alike.

Also here: **jump apexes** (the root's highest frame in a flight, where its vertical speed
goes from rising to falling while no foot joint is in contact; a flight lasts from
``min_span`` frames to ``MAX_FLIGHT_S`` (1 s) between two contacts; looked for only when the
foot joints include a left and a right one) and **holds** (spans
of at least ``hold_frames`` frames in which every joint stays within ``hold_cm`` of where it is
at the span's first frame: every channel still, up to that tolerance).

Frames here are clip rows; :meth:`Contacts.to_json` turns them into file frames.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from keyposes import body
from keyposes.clip import Clip
from keyposes.motion import Skeleton

__all__ = [
    "DEFAULT_HEIGHT_CM",
    "DEFAULT_HOLD_CM",
    "DEFAULT_HOLD_FRAMES",
    "DEFAULT_MIN_SPAN",
    "DEFAULT_SPEED_M_S",
    "Contacts",
    "clip_contacts",
    "contact_events",
    "detect_contacts",
    "find_holds",
    "foot_legs",
    "runs",
]

DEFAULT_HEIGHT_CM = 5.0
DEFAULT_SPEED_M_S = 0.5
DEFAULT_MIN_SPAN = 3
DEFAULT_HOLD_FRAMES = 10
DEFAULT_HOLD_CM = 0.1
RELEASE_DRIFT_CM = 20.0
FLOOR_PERCENTILE = 5.0
#: The longest flight a jump apex is looked for in (a 1.2 m high jump lasts about 1 s).
MAX_FLIGHT_S = 1.0

# marker labels of a foot: "LeftFoot", "Foot_Marker1", "LTOE", "RHEE", "LANK", "L_Heel" ...
_FOOT_MARKER = re.compile(r"foot|ankle|toe|heel|(?:^|[^a-z])[lr]_?(?:hee|ank|mt\d)", re.I)


def foot_legs(names: Sequence[str], skeleton: Skeleton | None) -> tuple[tuple[int, ...], ...]:
    """The foot joints of each leg, ankle first: ``((ankle, toe), ...)`` as joint indices.

    With a skeleton, each top joint of the ``feet`` body part of
    :func:`~keyposes.selection.optimal.joint_groups.joint_groups` is an ankle, and its toe is the
    child leading to the most joints (none when the foot has no child). For marker data
    every marker labelled like a foot, ankle, heel or toe is a leg of its
    own (``skeleton`` None). Empty when the clip has no foot.
    """
    names = tuple(str(n) for n in names)
    if skeleton is None:
        return tuple((j,) for j, n in enumerate(names) if _FOOT_MARKER.search(n))
    from keyposes.selection.optimal.joint_groups import joint_groups

    par = np.asarray(skeleton.parents, dtype=np.int64)
    feet = set(joint_groups(skeleton)["feet"])
    kids: list[list[int]] = [[] for _ in names]
    for j, p in enumerate(par):
        if 0 <= p < len(names):
            kids[p].append(j)

    def size(j: int) -> int:
        return 1 + sum(size(c) for c in kids[j])

    legs = []
    for j in sorted(feet):
        if par[j] in feet:
            continue
        below = [c for c in kids[j] if c in feet]
        legs.append((j,) if not below else (j, max(below, key=lambda c: (size(c), -c))))
    return tuple(legs)


@dataclass(frozen=True, eq=False)
class Contacts:
    """What :func:`detect_contacts` found on one clip (frames are clip rows).

    Attributes
    ----------
    joints : tuple of int
        The foot joints examined (indices into the clip's joints), leg by leg, ankle first.
    names : tuple of str
        Their names.
    legs : tuple of tuple of int
        For each leg, the positions in :attr:`joints` of its joints (ankle, then toe).
    up : int
        The vertical axis of the positions (0, 1 or 2).
    floor_cm : float
        The floor height along ``up``, cm.
    clearance_cm : ndarray of shape (n_feet,)
        Each joint's height above the floor when its foot rests, cm.
    heights_cm : ndarray of shape (n_frames, n_feet)
        Height above the floor less the clearance, cm (NaN where a marker is missing).
    in_contact : ndarray of shape (n_frames, n_feet), bool
    apexes : ndarray of shape (n_apexes,), int64
        Rows of jump apexes.
    holds : tuple of (int, int)
        Still spans ``(first, last)``, both ends included.
    note : str or None
        Why there are no contacts (no foot joint), else None.
    """

    joints: tuple[int, ...]
    names: tuple[str, ...]
    legs: tuple[tuple[int, ...], ...]
    up: int
    floor_cm: float | None
    clearance_cm: NDArray[np.float64]
    heights_cm: NDArray[np.float64]
    in_contact: NDArray[np.bool_]
    apexes: NDArray[np.int64]
    holds: tuple[tuple[int, int], ...]
    note: str | None = None

    @property
    def has_feet(self) -> bool:
        return bool(self.joints)

    def spans(self) -> dict[str, list[tuple[int, int]]]:
        """Contact spans ``(first, last)`` (both included) of each foot joint, by name."""
        return {name: runs(self.in_contact[:, i]) for i, name in enumerate(self.names)}

    def events(self) -> NDArray[np.int64]:
        """Sorted unique rows where any foot joint's contact starts or ends (onsets and
        releases: the first and the last frame of every span)."""
        return contact_events(self.in_contact)

    def to_json(self, source: str | None, start: int = 0) -> dict[str, Any]:
        """The ``keyposes contacts --json`` object: frames in file numbering (row + ``start``)."""
        out: dict[str, Any] = {
            "source": source,
            "floor_cm": None if self.floor_cm is None else round(float(self.floor_cm), 4),
            "contacts": {n: [[a + start, b + start] for a, b in s] for n, s in self.spans().items()},
            "apexes": [int(a) + start for a in self.apexes],
            "holds": [[a + start, b + start] for a, b in self.holds],
        }
        if self.note is not None:
            out["note"] = self.note
        return out


def runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """The runs of True in a 1-D bool array, as ``(first, last)`` pairs (both included)."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    d = np.diff(np.concatenate([[0], m, [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def contact_events(in_contact: ArrayLike) -> NDArray[np.int64]:
    """Sorted unique rows that start or end a run of True in any column of ``in_contact``
    (shape (n_frames, n_feet))."""
    c = np.asarray(in_contact, dtype=bool)
    if c.ndim == 1:
        c = c[:, None]
    ev = {x for i in range(c.shape[1]) for span in runs(c[:, i]) for x in span}
    return np.array(sorted(ev), dtype=np.int64)


def clip_contacts(clip: Clip, **options: Any) -> Contacts:
    """:func:`detect_contacts` on a clip's positions (``options``: its keyword arguments), along
    the clip's recorded up axis for skeletal data (``Clip.up_axis``: z for AMASS, y for BVH and
    ASF)."""
    if clip.skeleton is not None and "up" not in options:
        options = {**options, "up": 2 if clip.up_axis == "z" else 1}
    return detect_contacts(clip.positions, clip.joint_names, clip.skeleton, clip.fps, **options)


def vertical_axis(positions: ArrayLike, has_skeleton: bool) -> int:
    """1 (y) for skeleton files (BVH and ASF fix y up; a Z-up skeletal clip, AMASS, passes its
    axis: :func:`clip_contacts`); for marker data the axis :func:`keyposes.body.up_axis` finds
    (C3D files are often z up)."""
    return 1 if has_skeleton else body.up_axis(positions)


def detect_contacts(
    positions: ArrayLike,
    names: Sequence[str],
    skeleton: Skeleton | None,
    fps: float,
    *,
    height_cm: float = DEFAULT_HEIGHT_CM,
    speed_m_s: float = DEFAULT_SPEED_M_S,
    min_span: int = DEFAULT_MIN_SPAN,
    floor_cm: float | None = None,
    release_drift_cm: float = RELEASE_DRIFT_CM,
    hold_frames: int = DEFAULT_HOLD_FRAMES,
    hold_cm: float = DEFAULT_HOLD_CM,
    up: int | None = None,
) -> Contacts:
    """Foot contacts, jump apexes and holds (see the module notes).

    Parameters
    ----------
    positions : array_like of shape (n_frames, n_joints, 3)
        World joint (or marker) positions, cm; NaN where a marker is missing.
    names : sequence of str, length n_joints
    skeleton : Skeleton or None
        The hierarchy (its names are ``names``); None for marker data.
    fps : float
        Frames per second (speeds are in m/s).
    height_cm, speed_m_s : float
        Contact thresholds (lock under ``speed_m_s``, release over twice it).
    min_span : int
        Shortest contact span kept, frames.
    floor_cm : float, optional
        The floor height along the up axis, cm (estimated when None).
    release_drift_cm : float
        A locked joint that drifts further than this from where it locked is released.
    hold_frames : int
        Shortest hold, frames.
    hold_cm : float
        How far a joint may move in a hold, cm.
    up : int, optional
        The vertical axis (found from the data when None, see :func:`vertical_axis`).

    Returns
    -------
    Contacts
        With no foot joint, empty contacts and a ``note`` saying so (holds are still found).
    """
    P = np.asarray(positions, dtype=np.float64)
    if P.ndim != 3 or P.shape[-1] != 3:
        raise ValueError(f"positions must have shape (n_frames, n_joints, 3), got {P.shape}")
    if not (height_cm > 0 and speed_m_s > 0 and fps > 0):
        raise ValueError("height_cm, speed_m_s and fps must be > 0")
    if int(min_span) < 1 or int(hold_frames) < 2:
        raise ValueError("min_span must be >= 1 frame and hold_frames >= 2")
    n = P.shape[0]
    names = tuple(str(x) for x in names)
    parents = None if skeleton is None else np.asarray(skeleton.parents, dtype=np.int64)
    up = vertical_axis(P, skeleton is not None) if up is None else int(up)
    holds = find_holds(P, hold_frames=hold_frames, hold_cm=hold_cm)
    legs = foot_legs(names, skeleton)
    joints = tuple(j for leg in legs for j in leg)
    if not joints:
        what = "no marker labelled like a foot, ankle, heel or toe" if parents is None else "no foot joint"
        return Contacts(
            joints=(),
            names=(),
            legs=(),
            up=up,
            floor_cm=None,
            clearance_cm=np.zeros(0),
            heights_cm=np.zeros((n, 0)),
            in_contact=np.zeros((n, 0), dtype=bool),
            apexes=np.zeros(0, dtype=np.int64),
            holds=holds,
            note=f"{what} (the clip has no legs to plant): contacts skipped",
        )
    feet = P[:, list(joints), :]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames with every foot marker missing
        lowest = np.nanmin(feet[..., up], axis=1)
        low = float(np.nanpercentile(lowest, FLOOR_PERCENTILE)) if np.isfinite(lowest).any() else 0.0
        own = np.nanpercentile(feet[..., up], FLOOR_PERCENTILE, axis=0)
    clearance = np.maximum(np.where(np.isfinite(own), own - low, 0.0), 0.0)
    floor = low if floor_cm is None else float(floor_cm)
    heights = feet[..., up] - floor - clearance
    horizontal = [a for a in range(3) if a != up]
    flat = feet[..., horizontal]
    speed = _speed(flat, fps)
    legs_idx = []
    k = 0
    for leg in legs:
        legs_idx.append(tuple(range(k, k + len(leg))))
        k += len(leg)
    in_contact = np.zeros((n, len(joints)), dtype=bool)
    for i in range(len(joints)):
        locked = _lock(
            heights[:, i],
            speed[:, i],
            flat[:, i],
            height_cm=height_cm,
            speed_m_s=speed_m_s,
            release_drift_cm=release_drift_cm,
        )
        for a, b in runs(locked):
            if b - a + 1 >= int(min_span):
                in_contact[a : b + 1, i] = True
    # a flight needs both feet in the air: without a left and a right foot (a single tracked
    # leg, unlabelled foot markers) every swing would look like one
    sides = {body.side(names[j]) for j in joints}
    apexes = (
        _apexes(P, parents, up, in_contact, int(min_span), float(fps))
        if {"left", "right"} <= sides
        else np.zeros(0, dtype=np.int64)
    )
    return Contacts(
        joints=joints,
        names=tuple(names[j] for j in joints),
        legs=tuple(legs_idx),
        up=up,
        floor_cm=floor,
        clearance_cm=clearance,
        heights_cm=heights,
        in_contact=in_contact,
        apexes=apexes,
        holds=holds,
    )


def _speed(flat: NDArray[np.float64], fps: float) -> NDArray[np.float64]:
    """Horizontal speed (n_frames, n_feet) in m/s from (n_frames, n_feet, 2) cm: central
    differences inside, one-sided at the ends."""
    if flat.shape[0] < 2:
        return np.zeros(flat.shape[:2])
    v = np.gradient(flat, axis=0) * fps / 100.0
    return np.linalg.norm(v, axis=-1)


def _lock(height, speed, flat, *, height_cm, speed_m_s, release_drift_cm) -> NDArray[np.bool_]:
    """The frames one joint is locked (hysteresis with an anchor). A loop by hand: the drift
    test depends on where the current lock began, a state no array operation carries."""
    n = len(height)
    out = np.zeros(n, dtype=bool)
    anchor = None
    for t in range(n):
        h, v = height[t], speed[t]
        if anchor is None:
            if h < height_cm and v < speed_m_s:  # NaN (a missing marker) never locks
                anchor = flat[t]
                out[t] = True
        elif h < height_cm and v <= 2.0 * speed_m_s and np.hypot(*(flat[t] - anchor)) <= release_drift_cm:
            out[t] = True
        else:
            anchor = None
            if h < height_cm and v < speed_m_s:  # released by drift while still planted: relock
                anchor = flat[t]
                out[t] = True
    return out


def _apexes(P, parents, up, in_contact, min_flight, fps) -> NDArray[np.int64]:
    """One row per flight: a run of at least ``min_flight`` frames and at most
    ``MAX_FLIGHT_S`` seconds with no foot joint in contact, between two contacts (not at an end
    of the clip), whose root is highest at an interior frame where its vertical speed turns
    from rising to falling. Longer runs with no contact (sitting, hanging) are no jumps."""
    n = P.shape[0]
    if n < 3:
        return np.zeros(0, dtype=np.int64)
    root = body.root_track(P, markers=True) if parents is None else body.root_track(P, body.body_root(P, parents))
    y = root[:, up]
    v = np.gradient(y)
    out = []
    for a, b in runs(~in_contact.any(axis=1)):
        if a == 0 or b == n - 1 or b - a + 1 < min_flight or (b - a + 1) / fps > MAX_FLIGHT_S:
            continue
        t = a + int(np.argmax(y[a : b + 1]))
        if a < t < b and v[t - 1] > 0 and v[t + 1] < 0:
            out.append(t)
    return np.array(out, dtype=np.int64)


def find_holds(
    positions: ArrayLike, *, hold_frames: int = DEFAULT_HOLD_FRAMES, hold_cm: float = DEFAULT_HOLD_CM
) -> tuple[tuple[int, int], ...]:
    """Still spans ``(first, last)``: at least ``hold_frames`` frames in which every joint
    (missing markers ignored) stays within ``hold_cm`` of its position at the span's first
    frame. Spans do not overlap; each is as long as it goes from its first frame.

    A scan by hand, O(n_frames x span): each span's end depends on where it began.
    """
    P = np.asarray(positions, dtype=np.float64)
    n = P.shape[0]
    out: list[tuple[int, int]] = []
    s = 0
    while s < n - 1:
        t = s + 1
        while t < n:
            d = np.abs(P[t] - P[s])
            if np.nanmax(d, initial=0.0) > hold_cm:
                break
            t += 1
        if t - s >= int(hold_frames):
            out.append((s, t - 1))
            s = t
        else:
            s += 1
    return tuple(out)
