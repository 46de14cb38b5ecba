"""Compression ratio and rebuild error by clip and method (the paper's Figures 24 and 25)."""

from __future__ import annotations

import numpy as np

from keyposes.comparison import Comparison
from keyposes.plot._style import (
    _clip_name,
    _figure,
    _fit_texts,
    _legend,
    _method_colors,
    _target_axes,
    method_label,
)

# --------------------------------------------------------------------------- bars


def _as_list(items):
    if isinstance(items, (list, tuple)):
        return list(items)
    return [items]


def _results_of(item):
    """(clip name, {method: extraction}) for a comparison or a single extraction."""
    if isinstance(item, Comparison):
        return _clip_name(item), dict(item.results)
    return _clip_name(item), {item.key_name: item}


def _grouped_bars(ax, clips, methods, values, colors, fmt):
    n_m = max(1, len(methods))
    width = 0.8 / n_m
    xs = np.arange(len(clips))
    for m_i, method in enumerate(methods):
        vals = np.array([values[c].get(method, np.nan) for c in range(len(clips))], dtype=float)
        pos = xs - 0.4 + width * (m_i + 0.5)
        bars = ax.bar(
            pos,
            np.nan_to_num(vals, nan=0.0),
            width * 0.92,
            color=colors[method],
            label=method_label(method),
            gid="bars",
        )
        for b, v in zip(bars, vals, strict=False):
            if np.isfinite(v):
                ax.annotate(
                    fmt(v),
                    (b.get_x() + b.get_width() / 2, b.get_height()),
                    xytext=(0, 2),
                    textcoords="offset points",
                    ha="center",
                    va="bottom",
                    fontsize=6,
                    rotation=90 if n_m > 3 else 0,
                )
    ax.set_xticks(xs)
    ax.set_xticklabels(clips)
    ax.grid(axis="y", alpha=0.25)


def plot_compression(comparisons, *, ax=None, fig=None):
    """Compression ratio (keys / frames used, %) by clip and method (Figure 24).

    Parameters
    ----------
    comparisons : comparison or extraction, or a list of them
        One group of bars per clip, one bar per method (its ``record["compression_ratio"]``,
        else ``n_keys / n_frames``).

    Returns
    -------
    matplotlib.axes.Axes
        Bars are Rectangles with ``gid="bars"``, one per clip and method present.
    """
    items = _as_list(comparisons)
    ax = _target_axes(ax, fig, (max(6.0, 1.6 + 1.6 * len(items)), 4.2))
    clips: list = []
    values: list = []
    seen: dict[str, None] = {}
    for item in items:
        clip, results = _results_of(item)
        clips.append(clip)
        row = {}
        for name, res in results.items():
            seen.setdefault(name, None)
            row[name] = 100.0 * res.result.compression_ratio
        values.append(row)
    methods = list(seen)
    _grouped_bars(ax, clips, methods, values, _method_colors(methods), lambda v: f"{v:.1f}%")
    ax.set_xlabel("clip")
    ax.set_ylabel("key frames / frames used (%)")
    ax.set_title("Compression ratio by clip and method (paper: about 5%)")
    ax.set_ylim(0, max([max(r.values(), default=0) for r in values] + [1.0]) * 1.2)
    _legend(ax, fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), title="method")
    _fit_texts(ax.figure)
    return ax


def plot_mae(comparisons, *, fig=None, metric="mae"):
    """Rebuild error by method, one panel per clip (Figure 25 a-e).

    Parameters
    ----------
    comparisons : comparison or list of comparisons (or extractions)
    fig : matplotlib Figure, optional
    metric : {"mae", "position_mean_cm", "position_max_cm", ...}
        Which entry of ``record["errors"]`` to plot; ``"mae"`` is the paper's.

    Returns
    -------
    matplotlib.figure.Figure
        One Axes per clip; bars carry ``gid="bars"``; the lowest is labelled "best".
    """
    items = _as_list(comparisons)
    n = len(items)
    n_cols = min(n, 3)
    n_rows = int(np.ceil(n / n_cols))
    if fig is None:
        fig = _figure((4.2 * n_cols + 0.4, 3.4 * n_rows + 0.9))
    axes = fig.subplots(n_rows, n_cols, squeeze=False).reshape(-1)
    all_methods: dict[str, None] = {}
    for item in items:
        for name in _results_of(item)[1]:
            all_methods.setdefault(name, None)
    colors = _method_colors(list(all_methods))
    unit = "(deg / file units)" if metric == "mae" else ("(cm)" if metric.endswith("_cm") else "")
    for i, (item, ax) in enumerate(zip(items, axes, strict=False)):
        clip, results = _results_of(item)
        names = list(results)
        vals = np.array(
            [np.nan if (v := getattr(results[m].result.errors, metric)) is None else float(v) for m in names]
        )  # None: position errors of a clip without bone lengths
        counts = [len(results[m].keys) for m in names]
        bars = ax.bar(np.arange(len(names)), np.nan_to_num(vals), color=[colors[m] for m in names], gid="bars")
        best = int(np.nanargmin(vals)) if np.isfinite(vals).any() else -1
        same = len(set(counts)) == 1
        for i_b, (b, v) in enumerate(zip(bars, vals, strict=False)):
            if np.isfinite(v):
                text = f"{v:.3g}" if same else f"{v:.3g}\n({counts[i_b]} keys)"
                ax.annotate(
                    ("best\n" if i_b == best else "") + text,
                    (b.get_x() + b.get_width() / 2, b.get_height()),
                    xytext=(0, 2),
                    textcoords="offset points",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    fontweight="bold" if i_b == best else "normal",
                )
        ax.set_xticks(np.arange(len(names)))
        ax.set_xticklabels([method_label(m) for m in names], rotation=35, ha="right", fontsize=7)
        keys_txt = f"{counts[0]} keys" if same else "key counts differ"
        ax.set_title(f"({chr(97 + i) if i < 26 else i}) {clip}, {keys_txt}", fontsize="medium")
        name = "MAE" if metric == "mae" else metric.replace("_", " ")
        ax.set_ylabel(f"{name} {unit}".strip())
        ax.set_xlabel("method")
        ax.set_ylim(0, (np.nanmax(vals) if np.isfinite(vals).any() else 1.0) * 1.3)
        ax.grid(axis="y", alpha=0.25)
    for ax in axes[n:]:
        ax.set_visible(False)
    from matplotlib.patches import Patch

    _legend(
        fig,
        handles=[Patch(color=colors[m], label=method_label(m)) for m in all_methods],
        loc="outside lower center",
        ncol=min(len(all_methods), 6),
        fontsize="small",
    )
    what = "mean absolute channel error (paper's MAE)" if metric == "mae" else metric.replace("_", " ")
    fig.suptitle(f"Rebuild error by method: {what} (lower is better)")
    _fit_texts(fig)
    return fig
