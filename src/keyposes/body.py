"""Body geometry of joint positions, pure NumPy: sides, the moving root, subtrees, a camera.

The figures (:mod:`keyposes.plot`) and the report's player both draw a body from world joint
positions of shape (n_frames, n_joints, 3), centimetres, y up; what they share is here, so
that neither depends on the other.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

__all__ = ["body_root", "camera_axes", "moving_joints", "root_track", "side", "subtree", "up_axis", "y_up"]


_LIMB_WORDS = frozenset(
    (
        "hipjoint",
        "hip",
        "femur",
        "thigh",
        "upleg",
        "upperleg",
        "knee",
        "tibia",
        "shin",
        "leg",
        "lowerleg",
        "ankle",
        "foot",
        "toes",
        "toe",
        "toebase",
        "clavicle",
        "collar",
        "shoulder",
        "humerus",
        "arm",
        "uparm",
        "upperarm",
        "shldr",
        "elbow",
        "radius",
        "forearm",
        "lowerarm",
        "wrist",
        "hand",
        "fingers",
        "finger",
        "thumb",
        "index",
        "middle",
        "ring",
        "pinky",
        "eye",
        "ear",
        "buttock",
    )
)
_NAME_PARTS = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")


def side(name: str) -> str:
    """``"left"``, ``"right"`` or ``"centre"`` from a joint name, in the common conventions.

    ``LeftUpLeg`` / ``left_arm``, ``LHipJoint`` / ``RThumb``, ``lShldr`` / ``rThigh``,
    ``l_hip`` / ``R_Hand``, ``Hand_L`` / ``UpperLeg_R``, ``hand.L``, ``Bip01 L Thigh``,
    ``mixamorig:LeftArm`` and ASF's ``lhumerus`` / ``rfoot``; case does not matter.
    """
    words: list[str] = []
    for part in re.split(r"[^A-Za-z0-9]+", str(name)):
        words.extend(w.lower() for w in _NAME_PARTS.findall(part))
    for word in words:
        if word in ("left", "l"):
            return "left"
        if word in ("right", "r"):
            return "right"
    for word in words:
        rest = word[1:]
        if len(word) > 1 and word[0] in "lr" and (rest in _LIMB_WORDS or rest.rstrip("0123456789") in _LIMB_WORDS):
            return "left" if word[0] == "l" else "right"
    lower = str(name).lower()
    if "left" in lower:
        return "left"
    if "right" in lower:
        return "right"
    return "centre"


# A joint whose world position spans less than this over the clip (cm) stays put.
_STATIC_CM = 0.5


def moving_joints(positions):
    """(n_joints,) bool: the joints whose world position moves over the clip (by more than
    ``_STATIC_CM``, missing frames ignored); nothing moves in a one-frame clip."""
    P = np.asarray(positions, dtype=float)
    if P.ndim != 3 or P.shape[0] < 2:
        return np.zeros(P.shape[1] if P.ndim == 3 else 0, dtype=bool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # joints never visible
        span = np.nanmax(P, axis=0) - np.nanmin(P, axis=0)
    span = np.where(np.isfinite(span), span, 0.0).max(axis=1)
    return span > _STATIC_CM


def body_root(positions, parents) -> int:
    """Index of the body's root: the top joint of the hierarchy, or, where that joint stays
    put (an extra static root above the hips, as in Bandai-Namco's ``joint_Root``), the
    first joint below it where the moving part of the skeleton begins.

    From the top, while the current joint does not move and exactly one of its child
    subtrees moves, go down into that subtree. A skeleton whose hips are pinned in place
    (an in-place loop) stops at the hips, whose legs and spine both move.
    """
    if parents is None:
        return 0
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    if n == 0:
        return 0
    moving = moving_joints(positions)
    children: list[list[int]] = [[] for _ in range(n)]
    for j, p in enumerate(parents):
        if 0 <= p < n and p != j:
            children[p].append(j)
    sub_moving = moving.copy()
    depth = np.zeros(n, dtype=np.int64)
    for j in range(n):
        k, d = j, 0
        while 0 <= parents[k] < n and d <= n:
            k, d = int(parents[k]), d + 1
        depth[j] = d
    for j in np.argsort(-depth, kind="stable"):
        p = parents[j]
        if 0 <= p < n and sub_moving[j]:
            sub_moving[p] = True
    tops = [j for j in range(n) if not 0 <= parents[j] < n]
    root = next((j for j in tops if sub_moving[j]), tops[0] if tops else 0)
    for _ in range(n):
        if moving[root]:
            break
        live = [c for c in children[root] if sub_moving[c]]
        if len(live) != 1:
            break
        root = live[0]
    return int(root)


def subtree(parents, root) -> list:
    """``root`` and every joint below it, ``root`` first, the rest in skeleton order."""
    parents = np.asarray(parents, dtype=np.int64)
    inside = np.zeros(len(parents), dtype=bool)
    inside[root] = True
    changed = True
    while changed:
        grow = inside | ((parents >= 0) & inside[np.clip(parents, 0, None)])
        changed = bool((grow != inside).any())
        inside = grow
    return [int(root)] + [j for j in range(len(parents)) if inside[j] and j != root]


def up_axis(positions) -> int:
    """The vertical axis of marker data, whose up axis no format fixes (C3D files are often
    z up, BVH is y up): the axis along which the lowest point of each frame (a foot on the
    floor) moves least, between its 5th and 95th percentiles over the frames (points that
    did not move since the previous frame, lost markers held, left out).

    Examples
    --------
    >>> t = np.linspace(0, 1, 50)
    >>> feet = np.stack([np.stack([300 * t, 20 * t, 0 * t + 2], axis=1)] * 2, axis=1)
    >>> up_axis(feet + [[0, 0, 0], [5, 0, 90]])
    2
    """
    P = np.asarray(positions, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames with no visible point
        # a lost marker held where it was last seen (gap filling repeats its value exactly)
        # would be the "lowest point" on every axis it stays put on: only moving points count
        held = np.zeros(P.shape[:2], dtype=bool)
        held[1:] = (np.diff(P, axis=0) == 0).all(axis=-1)
        lo = np.nanmin(np.where(held[..., None], np.nan, P), axis=1)
        spread = np.nanpercentile(lo, 95, axis=0) - np.nanpercentile(lo, 5, axis=0)
    return 1 if not np.isfinite(spread).any() else int(np.nanargmin(spread))


def y_up(positions, up: int):
    """``positions`` rotated (a right-handed quarter turn) so that axis ``up`` becomes y."""
    P = np.asarray(positions, dtype=float)
    if up == 1:
        return P
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    return np.stack([x, z, -y] if up == 2 else [-y, x, z], axis=-1)


def root_track(positions, root=None, *, markers=False):
    """Root path (n_frames, 3) cm: joint ``root``, or the mean of the visible points where it
    is missing (marker data); frames with nothing visible take the nearest visible frame's value.

    With ``root`` None (no skeleton known) it is joint 0, unless joint 0 stays put while
    other joints move (an extra static root joint): then the mean of the moving joints.
    With ``markers=True`` (marker data, no skeleton) it is the per-frame median of the visible
    markers: a single marker is no root, and one lost and held where it was last seen (C3D
    gap filling) would otherwise leave the track, and every pose drawn around it, behind.
    """
    positions = np.asarray(positions, dtype=float)
    if markers and positions.ndim == 3:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # frames with no visible marker
            track = np.nanmedian(positions, axis=1)
        positions, root = track[:, None, :], 0
    elif root is None:
        root = 0
        if positions.ndim == 3 and positions.shape[1] > 1:
            moving = moving_joints(positions)
            if not moving[0] and moving.any():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    track = np.nanmean(positions[:, moving], axis=1)
                positions = np.concatenate([track[:, None], positions], axis=1)
    root = np.array(positions[:, root, :], dtype=float)
    bad = ~np.isfinite(root).all(axis=1)
    if bad.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # frames with no visible point
            root[bad] = np.nanmean(positions[bad], axis=1)
        bad = ~np.isfinite(root).all(axis=1)
        if bad.all():
            return np.zeros_like(root)
        if bad.any():
            t = np.arange(len(root))
            for c in range(3):
                root[bad, c] = np.interp(t[bad], t[~bad], root[~bad, c])
    return root


def camera_axes(positions, sides=None, root=None, *, markers=False):
    """Unit horizontal vector of the drawing's x axis, and what the camera looks along.

    When the root travels (more than 50 cm), x follows the principal direction of the
    root path in the ground (x, z) plane (y is up), oriented with the net travel: a side
    view. When it stays in place, x is the direction in which the body spreads most
    (root-relative joints), so jumping jacks are seen from the front. ``root`` is the
    root joint's index; ``markers`` says the points are markers (see :func:`root_track`).
    """
    track = root_track(positions, root, markers=markers)
    root = track[:, [0, 2]]
    if root.shape[0] > 1 and np.ptp(root, axis=0).max() > 50.0:
        _, _, vt = np.linalg.svd(root - root.mean(axis=0), full_matrices=False)
        d = vt[0]
        net = root[-1] - root[0]
        if np.dot(d, net) < 0:
            d = -d
        view = "side view across the root path"
    else:
        rel = (positions[:, :, [0, 2]] - root[:, None, :]).reshape(-1, 2)
        rel = rel[np.isfinite(rel).all(axis=1)]
        if len(rel) > 1:
            _, _, vt = np.linalg.svd(rel - rel.mean(axis=0), full_matrices=False)
            d = vt[0]
        else:
            d = np.array([1.0, 0.0])
        # Face the performer: their left limbs on the viewer's right.
        if sides is not None:
            left = [j for j, s in enumerate(sides) if s == "left"]
            right = [j for j, s in enumerate(sides) if s == "right"]
            if left and right:
                x = positions[..., [0, 2]] @ d
                if np.nanmean(x[:, left]) < np.nanmean(x[:, right]):
                    d = -d
        view = "root stays in place: front view (the body's widest spread)"
    return np.array([d[0], 0.0, d[1]]), view
