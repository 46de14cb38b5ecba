"""What every figure shares: colours, labels, the lazy matplotlib import, text fitting."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from keyposes.embedding import EMBEDDINGS
from keyposes.errors import MissingExtraError

SAVE_FORMATS = (".png", ".svg", ".pdf")

KEY_COLOR = "#d62728"
CURVE_COLORS = ("#1f77b4", "#2ca02c", "#9467bd")
ORIGINAL_COLOR = "#333333"
REBUILT_COLOR = "#ff7f0e"
SIDE_COLORS = {"left": "#1f77b4", "right": "#d62728", "centre": "#333333"}

# Fixed colours per method so every figure and the report agree.
_METHOD_COLORS = {
    "curves": "#d62728",
    "curves:tsne": "#d62728",
    "curves:pca": "#ff9896",
    "curves:isomap": "#e377c2",
    "uniform": "#7f7f7f",
    "saliency": "#2ca02c",
    "quaternion": "#1f77b4",
    "greedy": "#9467bd",
    "optimal": "#000000",
}
_FALLBACK_COLORS = ("#8c564b", "#17becf", "#bcbd22", "#aec7e8", "#ffbb78", "#98df8a", "#c5b0d5")

_METHOD_LABELS = {
    "curves:tsne": "t-SNE curves (paper)",
    "curves:pca": "PCA curves",
    "curves:isomap": "Isomap curves",
    "uniform": "uniform",
    "saliency": "curve saliency",
    "quaternion": "quaternion distance",
    "greedy": "greedy (top-down)",
    "optimal": "optimal (DP)",
}


# --------------------------------------------------------------------------- helpers


def _matplotlib():
    """Import matplotlib lazily; choose Agg when pyplot is not in use and there is no display."""
    try:
        import matplotlib
    except ImportError:
        raise MissingExtraError("figures need matplotlib", extra="plot") from None

    if (
        "matplotlib.pyplot" not in sys.modules
        and sys.platform.startswith("linux")
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    ):
        matplotlib.use("Agg")
    return matplotlib


def _figure(figsize):
    _matplotlib()
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _target_axes(ax, fig, figsize, **subplot_kw):
    """The Axes to draw into: ``ax`` if given, else a new one on ``fig`` or a new Figure."""
    if ax is not None:
        return ax
    if fig is None:
        fig = _figure(figsize)
    return fig.add_subplot(**subplot_kw)


def _wrap_to(text, fraction):
    """``text`` with each line longer than ``fraction`` of the longest one wrapped at spaces
    into as few lines as that allows, of balanced lengths."""
    import textwrap

    lines = text.split("\n")
    longest = max(len(line) for line in lines)
    limit = max(12, int(longest * fraction))
    out = []
    for line in lines:
        if len(line) <= limit:
            out.append(line)
            continue
        fewest = textwrap.wrap(line, limit, break_on_hyphens=False)
        n = len(fewest)
        for width in range(-(-len(line) // n), limit + 1):
            balanced = textwrap.wrap(line, width, break_on_hyphens=False)
            if len(balanced) <= n:
                fewest = balanced
                break
        out.extend(fewest)
    return "\n".join(out)


def _legend(owner, **kw):
    """``owner.legend(**kw)`` (an Axes or a Figure), remembered so that :func:`_fit_texts`
    can make it again with fewer columns."""
    leg = owner.legend(**kw)
    leg._keyposes_legend = (owner, kw)
    return leg


def _fit_texts(fig, *, rounds=8):
    """Make the titles, axis labels and legends of ``fig`` fit inside it.

    Draws the figure (without rendering) and, while some title or label reaches past an
    edge, wraps it at spaces to the room it has (it stays centred where it was); while a
    legend does, takes away one of its columns. Constrained layout makes room for what
    changed on the next draw.
    """
    if fig is None or getattr(fig, "draw_without_rendering", None) is None:
        return
    fig = getattr(fig, "figure", fig)
    done = set()
    for _ in range(rounds):
        fig.draw_without_rendering()
        W, H = fig.bbox.width, fig.bbox.height
        pad = 0.01 * W
        changed = False
        texts = [fig._suptitle, getattr(fig, "_supxlabel", None), getattr(fig, "_supylabel", None)]
        for a in fig.axes:
            if a.get_visible():
                texts += [a.title, a._left_title, a._right_title, a.xaxis.label, a.yaxis.label]
        for t in texts:
            if t is None or id(t) in done or not t.get_visible() or not t.get_text().strip():
                continue
            bb = t.get_window_extent()
            vertical = abs(((t.get_rotation() + 45) % 180) - 45) > 45
            lo, hi, size = (bb.y0, bb.y1, H) if vertical else (bb.x0, bb.x1, W)
            if lo >= -0.5 and hi <= size + 0.5:
                continue
            room = 2 * min((lo + hi) / 2, size - (lo + hi) / 2) - 2 * pad
            new = _wrap_to(t.get_text(), max(room, 0.2 * size) / max(hi - lo, 1.0))
            if new == t.get_text():
                done.add(id(t))  # nothing left to wrap
                continue
            t.set_text(new)
            changed = True
        legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend() is not None]
        for leg in legends:
            bb = leg.get_window_extent()
            made = getattr(leg, "_keyposes_legend", None)
            if made is None or (bb.x0 >= -0.5 and bb.x1 <= W + 0.5):
                continue
            owner, kw = made
            n_cols = int(kw.get("ncol", kw.get("ncols", 1)))
            if n_cols > 1:
                kw = {k: val for k, val in kw.items() if k not in ("ncol", "ncols")}
                if owner is fig:
                    leg.remove()
                _legend(owner, ncol=n_cols - 1, **kw)  # an Axes' new legend replaces its old one
                changed = True
        if not changed:
            return


def method_label(name: str) -> str:
    """A readable label for a method key such as ``"curves:tsne"``."""
    return _METHOD_LABELS.get(name, name)


def _method_colors(names) -> dict:
    colors, spare = {}, iter(_FALLBACK_COLORS * 4)
    for name in names:
        colors[name] = _METHOD_COLORS.get(name) or _METHOD_COLORS.get(name.split(":")[0]) or next(spare)
    return colors


def _clip_name(obj) -> str:
    src = getattr(obj, "source", None) or "clip"
    return Path(str(src)).name


def _describe(ex) -> str:
    """``"02_01.bvh - t-SNE curves (paper)"`` for titles."""
    return f"{_clip_name(ex)} - {method_label(ex.key_name)}"


def _embedding_label(name) -> str:
    entry = EMBEDDINGS.get(name or "")
    return entry.label if entry is not None else (name or "embedding")


def _keys(ex) -> np.ndarray:
    """The keys as rows of the extraction's arrays."""
    return ex.key_rows


def _frame_axis(ex, n_frames, time):
    """x values and label for frames ``0 .. n_frames - 1`` of ``ex``."""
    if time in ("frame", "frames"):
        return ex.start + np.arange(n_frames), "frame (file index)"
    if time in ("s", "seconds"):
        return np.arange(n_frames) / float(ex.fps), "time since first frame used (s)"
    raise ValueError(f"time must be 'frame' or 's', not {time!r}")


# ASF/AMC-style all-lowercase names: "lhand", "rfemur", "lhipjoint".
