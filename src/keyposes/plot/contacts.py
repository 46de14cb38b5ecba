"""Foot contacts over time, under the key marks: what keys a stance keeps planted."""

from __future__ import annotations

import numpy as np

from keyposes.body import side
from keyposes.plot._style import (
    KEY_COLOR,
    ORIGINAL_COLOR,
    SIDE_COLORS,
    _describe,
    _figure,
    _fit_texts,
    _frame_axis,
    _keys,
    _legend,
)

__all__ = ["plot_contacts"]


def plot_contacts(ex, contacts=None, *, fig=None, time="frame"):
    """Foot joint heights, and the contact spans, jump apexes and holds as lanes under the keys.

    Parameters
    ----------
    ex : extraction
        Needs ``clip`` (positions, cm), ``rebuilt_positions`` (n_frames, n_joints, 3) cm, ``keys``.
    contacts : keyposes.contacts.Contacts, optional
        The original's contacts (found with the defaults when None).
    fig : matplotlib Figure, optional
    time : {"frame", "s"}

    Returns
    -------
    matplotlib.figure.Figure
        Axes 0: the height of each foot joint above the floor less its clearance (cm),
        original solid and rebuilt dashed, with the contact height; axes 1: the lanes, keys on
        top (``gid="keys"``, one tick per key), then one lane per foot joint (its spans a
        ``broken_barh`` with ``gid="contacts:<joint>"``), the apexes (``gid="apexes"``) and
        the holds (``gid="holds"``). A clip without feet gets the keys and a note.
    """
    from keyposes.contacts import DEFAULT_HEIGHT_CM, clip_contacts

    c = clip_contacts(ex.clip) if contacts is None else contacts
    n = ex.clip.n_frames
    x, xlabel = _frame_axis(ex, n, time)
    step = float(x[1] - x[0]) if n > 1 else 1.0
    keys = _keys(ex)
    if fig is None:
        fig = _figure((10, 2.4 + 0.35 * (len(c.names) + 3) + 2.6))
    axes = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2.6, 0.35 * (len(c.names) + 3)]})
    ax, lanes = axes
    e = ex.result.errors
    if c.has_feet:
        R = np.asarray(ex.rebuilt_positions, dtype=float)[:, list(c.joints), c.up] - c.floor_cm - c.clearance_cm
        for i, name in enumerate(c.names):
            color = SIDE_COLORS[side(name)]
            lw = 1.4 if i in {leg[-1] for leg in c.legs} else 0.9
            ax.plot(x, c.heights_cm[:, i], color=color, lw=lw, label=f"{name} (original)")
            ax.plot(x, R[:, i], color=color, lw=lw, ls="--", alpha=0.8)
        ax.plot([], [], color="0.3", ls="--", label="dashed: rebuilt from the keys")
        ax.axhline(DEFAULT_HEIGHT_CM, color="0.4", lw=0.8, ls=":", label=f"contact height {DEFAULT_HEIGHT_CM:g} cm")
        ax.set_ylabel("height above the floor\nless resting height (cm)")
        drift = "" if e.stance_drift_max_cm is None else f"; stance drift up to {e.stance_drift_max_cm:.3g} cm"
        skate = "" if e.skate_cm is None else f", skate {e.skate_cm:.3g} cm/frame"
        ratio = (
            ""
            if e.skating_ratio is None
            else (f", skating ratio {e.skating_ratio:.3f} (original {e.skating_ratio_original:.3f})")
        )
        ax.set_title(f"Feet: {_describe(ex)}\nfloor {c.floor_cm:.3g} cm{drift}{skate}{ratio}", fontsize="medium")
        _legend(ax, loc="upper right", fontsize="x-small", ncol=2, framealpha=0.85)
    else:
        ax.text(0.5, 0.5, c.note or "no feet", transform=ax.transAxes, ha="center", va="center")
        ax.set_title(f"Feet: {_describe(ex)}", fontsize="medium")
    ax.grid(alpha=0.25)
    rows = ["keys", *c.names, "apexes", "holds"]
    lanes.vlines(x[keys], len(rows) - 1 - 0.4, len(rows) - 1 + 0.4, color=KEY_COLOR, lw=1.2, gid="keys")
    for i, name in enumerate(c.names):
        y = len(rows) - 2 - i
        spans = [(x[a] - step / 2, (b - a + 1) * step) for a, b in c.spans()[name]]
        lanes.broken_barh(
            spans, (y - 0.35, 0.7), facecolors=SIDE_COLORS[side(name)], alpha=0.75, gid=f"contacts:{name}"
        )
    lanes.scatter(x[c.apexes], np.ones(len(c.apexes)), marker="^", color=ORIGINAL_COLOR, s=30, gid="apexes")
    lanes.broken_barh(
        [(x[a] - step / 2, (b - a + 1) * step) for a, b in c.holds], (-0.35, 0.7), facecolors="0.5", gid="holds"
    )
    lanes.set_yticks(range(len(rows)), list(reversed(rows)), fontsize="small")
    lanes.set_ylim(-0.6, len(rows) - 0.4)
    lanes.set_xlim(x[0] - step / 2, x[-1] + step / 2)
    lanes.set_xlabel(xlabel)
    lanes.grid(alpha=0.25, axis="x")
    _fit_texts(fig)
    return fig
