"""The key poses side by side along the walk (the paper's Figures 8-21)."""

from __future__ import annotations

import warnings

import numpy as np

from keyposes import body as geometry
from keyposes.clip import NO_POSITIONS
from keyposes.errors import SettingsError
from keyposes.plot._style import (
    SIDE_COLORS,
    _describe,
    _figure,
    _fit_texts,
    _keys,
    _legend,
    _matplotlib,
)

#: How many key poses a figure draws by default (``--max-poses``); more are chosen evenly.
MAX_POSES = 48

# --------------------------------------------------------------------------- poses


def _pose_layout(root, keys, *, gap, stretch):
    """Horizontal slot of each key pose: the distance the root (``root``, its path
    (n_frames, 3) cm) travelled between keys, stretched, but never closer than ``gap``
    (cm, in the drawing)."""
    step = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(step)])
    slots = [0.0]
    for a, b in zip(keys[:-1], keys[1:], strict=False):
        slots.append(slots[-1] + max(gap, stretch * (travelled[b] - travelled[a])))
    return np.asarray(slots)


def plot_poses(ex, *, ax=None, fig=None, max_poses=MAX_POSES, per_row=None, stretch=1.0, which="even"):
    """The key poses as stick figures in a fixed side camera along the root path (Figures 20-23).

    The camera looks across the root's main direction of travel (orthographic, y up), so
    a walk reads left to right. Poses are placed by the distance the root travelled
    between keys (times ``stretch``) but never overlap; long strips wrap into rows. Left
    limbs are blue, right limbs red, the spine black; each pose is labelled with its file
    frame number.

    Parameters
    ----------
    ex : extraction
        Needs ``positions`` (n_frames, n_joints, 3) cm, ``parents`` (n_joints,), ``keys``,
        ``joint_names``.
    ax, fig : optional
    max_poses : int
        At most this many poses are drawn (default :data:`MAX_POSES`; the paper showed the
        first 100 of 188).
    per_row : int, optional
        Poses per row; default: all in one row up to 12, else about 12 to 16 a row.
    stretch : float
        Scale applied to the root path distance between consecutive keys.
    which : {"even", "first"}
        Which keys to draw when there are more than ``max_poses``: evenly spread over the
        whole clip (the default), or the first ones, as the paper did.

    Returns
    -------
    matplotlib.axes.Axes
        Each pose is one LineCollection with ``gid="pose"`` (one per drawn key).
    """
    _matplotlib()
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    if not ex.clip.positions_known:
        where = f"{ex.result.source}: " if ex.result.source else ""
        raise SettingsError(f"{where}the poses figure draws joint positions; {NO_POSITIONS}")
    P = np.asarray(ex.positions, dtype=float)
    # Marker data (C3D) has no skeleton: its poses are drawn as points, made y up first
    # (C3D files are often z up; BVH is y up by definition).
    parents = None if ex.parents is None else np.asarray(ex.parents, dtype=np.int64)
    if parents is None:
        P = geometry.y_up(P, geometry.up_axis(P))
    elif ex.clip.up_axis == "z":  # a Z-up skeletal clip (AMASS): its recorded up axis made y
        P = geometry.y_up(P, 2)
    names = list(ex.joint_names)
    root = None
    if parents is not None:
        # Only the body: the travelling root and what hangs below it. A joint above it that
        # stays put (an extra static root at the origin) is neither drawn nor followed.
        body = geometry.subtree(parents, geometry.body_root(P, parents))
        index = {j: i for i, j in enumerate(body)}
        P = P[:, body]
        parents = np.array([index.get(int(parents[j]), -1) for j in body], dtype=np.int64)
        names = [names[j] for j in body]
        root = 0
    keys = _keys(ex)
    n_keys = len(keys)
    if which not in ("first", "even"):
        raise ValueError(f"which must be 'first' or 'even', not {which!r}")
    shown = keys
    if n_keys > max_poses:
        if which == "first":
            shown = keys[:max_poses]
        else:
            shown = keys[np.unique(np.round(np.linspace(0, n_keys - 1, max_poses)).astype(int))]
    seg_side = [geometry.side(name) for name in names]
    markers = parents is None
    along, view = geometry.camera_axes(P, seg_side, root, markers=markers)
    u = P @ along  # horizontal in the drawing, cm
    v = P[..., 1]
    track = geometry.root_track(P, root, markers=markers)
    u_root = track @ along
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-missing marker frames
        height = float(np.nanmax(v) - np.nanmin(v)) if np.isfinite(v).any() else 1.0
        ground = float(np.nanpercentile(np.nanmin(v, axis=1), 2)) if np.isfinite(v).any() else 0.0
        if parents is None and np.isfinite(u).any():
            # Markers: a gap-filled marker held where it was last seen can sit metres from the
            # body, so the width is six times the median distance of the markers from their centre.
            centre = np.nanmedian(u, axis=1, keepdims=True)
            spread = 6.0 * np.nanmedian(np.abs(u - centre), axis=1)
        else:
            spread = np.nanmax(u, axis=1) - np.nanmin(u, axis=1) if np.isfinite(u).any() else None
        width = float(np.nanpercentile(spread, 90)) if spread is not None else 1.0
    width = width if np.isfinite(width) and width > 1e-6 else 1.0
    height = height if height > 1e-6 else 1.0
    gap = max(width, 0.25 * height) * 1.15
    if per_row is None:
        per_row = len(shown) if len(shown) <= 12 else int(np.ceil(len(shown) / np.ceil(len(shown) / 16)))
    per_row = max(1, int(per_row))
    n_rows = max(1, int(np.ceil(len(shown) / per_row)))
    row_height = height * 1.4

    rows = [shown[r * per_row : (r + 1) * per_row] for r in range(n_rows)]
    slots = [_pose_layout(track, row, gap=gap, stretch=stretch) for row in rows]
    # Where the drawn poses reach, left and right (cm in the drawing).
    reach_lo, reach_hi = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for row, row_slots in zip(rows, slots, strict=False):
            for slot, k in zip(row_slots, row, strict=False):
                uk = u[k] + (slot - u_root[k])
                if np.isfinite(uk).any():
                    reach_lo.append(float(np.nanmin(uk)))
                    reach_hi.append(float(np.nanmax(uk)))
    left = min(reach_lo, default=-0.5 * gap)
    right = max(reach_hi, default=0.5 * gap)
    # A 1 m scale bar instead of a y axis (rows share one scale), clear of the first poses.
    bar_x = left - 0.18 * gap
    x_lo, x_hi = bar_x - 0.22 * gap, right + 0.12 * gap
    y_lo, y_hi = -(n_rows - 1) * row_height - 0.2 * height, 1.08 * height
    if ax is None:
        if fig is None:
            fig_w = float(np.clip(1.2 + 1.05 * min(per_row, len(shown)), 5.0, 18.0))
            fig_h = float(np.clip(fig_w * (y_hi - y_lo) / (x_hi - x_lo) + 0.9, 2.5, 24.0))
            fig = _figure((fig_w, fig_h))
        ax = fig.add_subplot()
    bones = [] if parents is None else [(j, int(parents[j])) for j in range(len(parents)) if parents[j] >= 0]
    colors = [SIDE_COLORS[seg_side[j]] for j, _ in bones]
    point_colors = [SIDE_COLORS[side] for side in seg_side]
    fontsize = 7 if len(shown) > 20 else 8
    for r, (row, row_slots) in enumerate(zip(rows, slots, strict=False)):
        y0 = -r * row_height
        ax.plot([x_lo, x_hi], [y0, y0], color="0.8", lw=0.8, zorder=0)
        for slot, k in zip(row_slots, row, strict=False):
            du = slot - u_root[k]
            if parents is None:
                ax.scatter(u[k] + du, v[k] - ground + y0, s=6, c=point_colors, gid="pose")
            else:
                segs = [
                    ((u[k, a] + du, v[k, a] - ground + y0), (u[k, b] + du, v[k, b] - ground + y0)) for a, b in bones
                ]
                ax.add_collection(LineCollection(segs, colors=colors, linewidths=1.5, capstyle="round", gid="pose"))
            ax.text(slot, y0 - 0.05 * height, str(ex.start + int(k)), ha="center", va="top", fontsize=fontsize)
    # the longest round bar that fits a row: 1 m for a body, less for a few markers on a leg
    bar = next((b for b in (100.0, 50.0, 20.0, 10.0) if b <= 1.2 * height), 5.0)
    bar_text = "1 m" if bar == 100.0 else f"{bar:g} cm"
    ax.plot([bar_x, bar_x], [0, bar], color="0.35", lw=2.5, solid_capstyle="butt", gid="scale_bar")
    ax.text(bar_x - 0.06 * gap, bar / 2, bar_text, rotation=90, ha="right", va="center", fontsize=fontsize)
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_aspect("equal")
    ax.set_yticks([])
    ax.set_xticks([])
    for spine in ("top", "right", "left", "bottom"):
        ax.spines[spine].set_visible(False)
    ax.set_xlabel(
        f"{view}; poses spaced by the root path (x{stretch:g}) without overlapping; numbers are file frame numbers"
    )
    ax.set_ylabel(f"height (bar = {bar_text})")
    shown_txt = (
        f"{len(shown)} keys"
        if len(shown) == n_keys
        else (
            f"first {len(shown)} of {n_keys} keys"
            if which == "first"
            else f"{len(shown)} of {n_keys} keys, evenly chosen"
        )
    )
    ax.set_title(f"Key poses: {_describe(ex)} ({shown_txt})")
    labels = {"left": "left limbs", "right": "right limbs", "centre": "spine / head"}
    if parents is None:
        labels = {"left": "left markers", "right": "right markers", "centre": "markers"}
    drawn = {seg_side[j] for j, _ in bones} if parents is not None else set(seg_side)
    handles = [
        Line2D([], [], color=SIDE_COLORS[s], lw=2, label=labels[s]) for s in ("left", "right", "centre") if s in drawn
    ]
    if parents is not None or len(handles) > 1:  # one colour of markers needs no legend
        # above the axes, on the right: a pose with raised arms reaches the top of its row
        _legend(
            ax,
            handles=handles,
            loc="lower right",
            bbox_to_anchor=(1.0, 1.0),
            fontsize="small",
            ncol=3,
            framealpha=0.9,
            borderaxespad=0.2,
        )
    _fit_texts(ax.figure)
    return ax
