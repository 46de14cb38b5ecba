"""Rebuild error over time and error versus the number of keys."""

from __future__ import annotations

import numpy as np

from keyposes.clip import NO_POSITIONS
from keyposes.plot._style import (
    KEY_COLOR,
    _clip_name,
    _describe,
    _figure,
    _fit_texts,
    _frame_axis,
    _keys,
    _legend,
    _method_colors,
    _target_axes,
    method_label,
)
from keyposes.reconstruction import describe_mode

# --------------------------------------------------------------------------- errors


def plot_errors(ex, comparison=None, *, fig=None, time="frame"):
    """Rebuild error over time with the key frames; with a comparison, error versus keys.

    Parameters
    ----------
    ex : extraction
        Needs ``channel_error`` (n_frames,) (mean absolute channel error: degrees for
        rotation channels, file units for the root translation, as the paper's MAE),
        ``position_error`` (n_frames,) cm, ``keys``.
    comparison : comparison, optional
        Adds a panel with the MAE against the number of keys of every method in
        ``comparison.error_curves`` (the optimum dashed), and each method's own result.
    fig : matplotlib Figure, optional
    time : {"frame", "s"}

    Returns
    -------
    matplotlib.figure.Figure
        Axes 0: channel error; axes 1: position error; axes 2 (with a comparison): error
        versus keys. The key markers on axes 0 and 1 are scatter artists with
        ``gid="keys"`` (n_keys points each).
    """
    ce = np.asarray(ex.channel_error, dtype=float)
    pe = np.asarray(ex.position_error, dtype=float)
    n_frames = ce.shape[0]
    n_panels = 3 if comparison is not None else 2
    if fig is None:
        fig = _figure((10, 2.6 * n_panels + 0.6))
    axes = fig.subplots(n_panels, 1, squeeze=False)[:, 0]
    x, xlabel = _frame_axis(ex, n_frames, time)
    keys = _keys(ex)
    errors = ex.result.errors
    point = "marker" if ex.result.format == "c3d" else "joint"
    panels = [
        (axes[0], ce, "mean |channel error|\n(deg; root translation in file units)", "", "channel"),
        (axes[1], pe, f"mean {point} position\nerror (cm)", " cm", "position"),
    ]
    if not errors.positions_known:  # no bone lengths (AMASS without a body model): said, not drawn
        panels = panels[:1]
        axes[1].text(
            0.5, 0.5, NO_POSITIONS, transform=axes[1].transAxes, ha="center", va="center", wrap=True, gid="no_positions"
        )
        axes[1].set_axis_off()
    for ax, err, ylabel, unit, name in panels:
        ax.plot(x, err, color="#1f77b4", lw=1.2, label=f"{name} error (mean {_nanstat(np.nanmean, err):.3g}{unit})")
        ax.scatter(x[keys], err[keys], s=16, color=KEY_COLOR, zorder=5, label=f"key frames ({len(keys)})", gid="keys")
        worst = int(np.nanargmax(err)) if np.isfinite(err).any() else 0
        # the note sits inside the axes, top left, clear of the legend (top right); a ring
        # marks the frame it names
        where = f"frame {x[worst]:g}" if time in ("frame", "frames") else f"{x[worst]:.2f} s"
        ax.scatter([x[worst]], [err[worst]], s=60, facecolors="none", edgecolors="black", lw=1.0, zorder=6, gid="worst")
        ax.text(
            0.01,
            0.97,
            f"largest (ringed): {where}, {err[worst]:.3g}{unit}",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=8,
            gid="worst_note",
            bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.85),
        )
        ax.set_ylabel(ylabel)
        ax.set_xlabel(xlabel)
        ax.set_xlim(x[0], x[-1])
        top = max(_nanstat(np.nanmax, err), 1e-9) if np.isfinite(err).any() else 1.0
        # keys (error 0) drawn whole; above the data, room for the note and the legend (two
        # rows, about a quarter of the panel), so that neither covers a peak at either end
        ax.set_ylim(-0.03 * top, 1.45 * top)
        ax.grid(alpha=0.25)
        _legend(ax, loc="upper right", fontsize="small", framealpha=0.85)
    rebuild = ex.result.settings.rebuild
    how = describe_mode(rebuild, skeleton=ex.clip.skeleton is not None)
    axes[0].set_title(
        f"Rebuild error over time: {_describe(ex)}\nchannels: linear interpolation between keys (the paper's)"
    )
    if errors.positions_known:
        axes[1].set_title(
            f"{point.capitalize()} positions ({how} between keys): p99 {errors.position_p99_cm:.3g} cm over every "
            f"{point} in every frame; worst {errors.position_max_cm:.3g} cm, {errors.position_max_joint} at frame "
            f"{errors.position_max_frame}",
            fontsize="medium",
        )
    if comparison is not None:
        _plot_error_curves(comparison, axes[2])
    _fit_texts(fig)
    return fig


def _nanstat(fn, a, *args):
    """``fn`` over the finite values of ``a`` (NaN where there are none), without warnings."""
    a = np.asarray(a, dtype=float)
    return float(fn(a, *args)) if np.isfinite(a).any() else float("nan")


def plot_error_curves(comparison, *, ax=None, fig=None):
    """Error (MAE of the paper's linear rebuild) against the number of keys, every method.

    ``comparison`` needs ``error_curves`` (``pipeline.compare(..., error_curves=True)``);
    the optimum is dashed. Returns the Axes.
    """
    ax = _target_axes(ax, fig, (7.5, 4.5))
    _plot_error_curves(comparison, ax)
    _fit_texts(ax.figure)
    return ax


def _plot_error_curves(comparison, ax):
    curves = dict(comparison.error_curves)
    names = list(curves)
    colors = _method_colors(list(names) + list(comparison.results))
    for name in names:
        counts, mae = (np.asarray(a, dtype=float) for a in curves[name])
        style = dict(color=colors[name], label=method_label(name))
        if name == "optimal":
            style.update(ls="--", lw=2.0)
        if len(counts) == 1:
            ax.plot(counts, mae, marker="o", ms=7, ls="none", **style)
        else:
            ax.plot(counts, mae, lw=style.pop("lw", 1.4), **style)
    for name, res in comparison.results.items():
        if name in curves:
            continue
        mae = res.result.errors.mae
        if mae is not None:
            ax.plot([len(res.keys)], [mae], marker="D", ms=6, ls="none", color=colors[name], label=method_label(name))
    n_keys = getattr(comparison, "n_keys", None)
    if n_keys is not None and n_keys > 0:
        ax.axvline(n_keys, color="0.5", lw=0.8, ls=":", label=f"{n_keys} keys (the comparison)")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter

    plain = FuncFormatter(lambda v, _: f"{v:g}")
    ax.yaxis.set_major_formatter(plain)

    def minor(v, _):  # label the minor ticks at 2, 3 and 5 of each decade
        return f"{v:g}" if v > 0 and round(v / 10 ** np.floor(np.log10(v))) in (2, 3, 5) else ""

    ax.yaxis.set_minor_formatter(FuncFormatter(minor))
    ax.set_xlabel("number of key frames")
    ax.set_ylabel("MAE over all channels\n(paper's formula, log scale)")
    ax.set_title(f"Error versus number of keys: {_clip_name(comparison)}", fontsize="medium")
    ax.grid(alpha=0.25, which="both")
    _legend(ax, loc="upper right", fontsize="small", ncol=2, framealpha=0.85)
