"""A clip's up axis: turning a Z-up skeletal clip (AMASS) into the Y-up one BVH and glTF expect.

The turn is the right-handed quarter turn about x that takes z to y, ``(x, y, z) -> (x, z,
-y)`` (:func:`keyposes.body.y_up` does the same to positions). On a skeleton only the roots
change: each root's rotation is premultiplied by the turn and its translation turned, so
every joint's world position is turned and every local rotation below the roots is as it was.
"""

from __future__ import annotations

import numpy as np

from keyposes.kinematics import local_quaternions, local_translations
from keyposes.motion import POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton
from keyposes.rotations import quat_mul, quat_rotate, quat_to_euler

__all__ = ["Z_TO_Y", "y_up_motion"]

#: The quarter turn about x taking z up to y up, (w, x, y, z).
Z_TO_Y = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])


def y_up_motion(motion: Motion) -> Motion:
    """``motion`` turned to y up (itself when it is y up already).

    Parameters
    ----------
    motion : Motion
        Skeletal data; each root joint has three rotation channels and either three position
        channels or none.

    Returns
    -------
    Motion
        ``up_axis="y"``; root rotation channels re-expressed in their own order (each frame's
        angles the equivalent triple nearest the original's), root position channels and
        offsets turned; every other value unchanged. World joint positions are those of
        ``motion`` turned by :data:`Z_TO_Y`.

    Raises
    ------
    ValueError
        Marker data, or a root whose channels cannot carry the turn.
    """
    if motion.up_axis == "y":
        return motion
    sk = motion.skeleton
    if sk is None:
        raise ValueError("marker data has no skeleton to turn")
    values = np.array(motion.values, dtype=np.float64, copy=True)
    offsets = np.array(sk.offsets, copy=True)
    starts = sk.channel_offsets()
    q = local_quaternions(motion)
    t = local_translations(motion)
    for root in map(int, np.flatnonzero(sk.parents < 0)):
        chans = sk.channels[root]
        rot = [starts[root] + i for i, c in enumerate(chans) if c in ROTATION_CHANNELS]
        pos = {c: starts[root] + i for i, c in enumerate(chans) if c in POSITION_CHANNELS}
        if len(rot) != 3 or len(pos) not in (0, 3):
            raise ValueError(
                f"root joint {sk.names[root]!r} needs three rotation channels and three or no "
                "position channels to be turned"
            )
        order = sk.rotation_order(root)
        values[:, rot] = quat_to_euler(quat_mul(Z_TO_Y, q[:, root]), order, near=values[:, rot])
        offsets[root] = quat_rotate(Z_TO_Y, sk.offsets[root])
        if pos:
            additive = bool(sk.additive_positions and sk.additive_positions[root])
            turned = quat_rotate(Z_TO_Y, t[:, root] - sk.offsets[root] if additive else t[:, root])
            for axis, c in enumerate(POSITION_CHANNELS):
                values[:, pos[c]] = turned[:, axis]
    skeleton = Skeleton(
        names=sk.names,
        parents=sk.parents,
        offsets=offsets,
        channels=sk.channels,
        end_sites=sk.end_sites,
        additive_positions=sk.additive_positions,
    )
    return motion.replace(values=values, skeleton=skeleton, up_axis="y")
