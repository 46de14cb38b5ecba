"""The data the HTML report's skeleton player draws for one extraction (numbers and joint
names only: :mod:`keyposes.report` escapes it where it writes it)."""

from __future__ import annotations

import math

import numpy as np

from keyposes import body as geometry

__all__ = ["MAX_PLAYER_FRAMES", "player_data"]

MAX_PLAYER_FRAMES = 1500
"""Longer clips are subsampled for the player only (every key frame is always kept)."""


def player_data(ex, *, max_frames=MAX_PLAYER_FRAMES) -> dict:
    """The JSON the player reads for one extraction.

    Positions are rounded to 0.1 cm and stored as integers in tenths of a centimetre.
    Clips longer than ``max_frames`` are subsampled evenly for the player; every key
    frame is kept, so clicking a key always lands on it.

    Returns
    -------
    dict
        ``joint_names``, ``parents``, ``fps``, ``start``, ``frames`` (S,) 0-based,
        ``step``, ``orig`` and ``rebuilt`` (S * n_joints * 3) ints or None, ``keys``,
        ``pos_err`` (S,) cm, ``chan_err`` (S,), ``along`` [x, z], ``root`` (S * 2) the
        root's ground position (x, z) in tenths of a cm (the camera follows it), ``method``,
        ``contacts``: the original's foot contacts (:func:`keyposes.contacts.clip_contacts`) as
        ``{"joints": [names], "spans": [[[first, last], ...] per joint], "apexes": [...],
        "holds": [[first, last], ...]}``, 0-based frames like ``keys``.
    """
    P = np.asarray(ex.positions, dtype=float)
    R = np.asarray(ex.rebuilt_positions, dtype=float) if ex.rebuilt_positions is not None else None
    names = [str(j) for j in ex.joint_names]
    parents = [-1] * len(names) if ex.parents is None else [int(p) for p in np.asarray(ex.parents)]
    if ex.parents is not None:
        if ex.clip.up_axis == "z":  # a Z-up skeletal clip (AMASS): its recorded up axis made y
            P = geometry.y_up(P, 2)
            R = geometry.y_up(R, 2) if R is not None else None
        # draw the body only, as plot_poses does: not a static extra root above the hips
        keep = geometry.subtree(parents, geometry.body_root(P, parents))
        index = {j: i for i, j in enumerate(keep)}
        parents = [index.get(parents[j], -1) for j in keep]
        names = [names[j] for j in keep]
        P = P[:, keep]
        R = R[:, keep] if R is not None else None
    else:  # marker data: made y up, as the poses figure does
        up = geometry.up_axis(P)
        P = geometry.y_up(P, up)
        R = geometry.y_up(R, up) if R is not None else None
    n = P.shape[0]
    keys = ex.key_rows
    step = max(1, int(math.ceil(n / max_frames)))
    frames = np.union1d(np.arange(0, n, step), keys)
    frames = np.union1d(frames, [n - 1]).astype(np.int64)
    markers = ex.parents is None
    along, _ = geometry.camera_axes(P, [geometry.side(j) for j in names], markers=markers)

    def tenths(a):
        a = np.round(a[frames] * 10.0).reshape(-1)
        if np.isfinite(a).all():
            return a.astype(np.int64).tolist()
        return [int(v) if math.isfinite(v) else None for v in a.tolist()]

    def rounded(a, nd):
        a = np.asarray(a, dtype=float)[frames]
        return [round(v, nd) if math.isfinite(v) else None for v in a.tolist()]

    return {
        "joint_names": names,
        "parents": parents,
        "fps": float(ex.fps),
        "start": int(ex.start),
        "frames": frames.tolist(),
        "step": step,
        "orig": tenths(P),
        "rebuilt": tenths(R) if R is not None else None,
        "keys": keys.tolist(),
        "pos_err": rounded(ex.position_error, 3),
        "chan_err": rounded(ex.channel_error, 4),
        "along": [float(along[0]), float(along[2])],
        "root": np.round(geometry.root_track(P, markers=markers)[frames][:, [0, 2]] * 10.0)
        .astype(np.int64)
        .reshape(-1)
        .tolist(),
        "method": ex.key_name,
        "contacts": _contacts_data(ex),
    }


def _contacts_data(ex) -> dict:
    """The contact lanes of the player (0-based frames, both ends of a span included)."""
    from keyposes.contacts import clip_contacts

    c = clip_contacts(ex.clip)
    spans = c.spans()
    return {
        "joints": list(c.names),
        "spans": [[list(s) for s in spans[n]] for n in c.names],
        "apexes": [int(a) for a in c.apexes],
        "holds": [list(h) for h in c.holds],
        "note": c.note,
    }
