"""The characteristic curves over time and the manifold they trace (the paper's Figures 2-7)."""

from __future__ import annotations

import numpy as np

from keyposes.plot._style import (
    CURVE_COLORS,
    KEY_COLOR,
    _describe,
    _embedding_label,
    _fit_texts,
    _frame_axis,
    _keys,
    _legend,
    _matplotlib,
    _target_axes,
)

# --------------------------------------------------------------------------- curves


def plot_curves(ex, *, ax=None, fig=None, time="frame", show_raw=True):
    """The three characteristic curves over time with the key frames (Figures 2-10).

    Parameters
    ----------
    ex : extraction
        Needs ``curves`` (n_frames, 3), the smoothed embedding, or at least ``Y``
        (n_frames, 3); ``keys`` (n_keys,) 0-based.
    ax, fig : matplotlib Axes or Figure, optional
        Where to draw; by default a new Figure.
    time : {"frame", "s"}
        x axis in file frame indices or in seconds since the first frame used.
    show_raw : bool
        Also draw the unsmoothed embedding ``Y`` faintly behind the curves.

    Returns
    -------
    matplotlib.axes.Axes
        The key frames are one scatter artist with ``gid="keys"``, one point per key and
        curve (3 n_keys points).
    """
    curves = ex.curves if ex.curves is not None else ex.Y
    if curves is None:
        raise ValueError(
            f"method {ex.method!r} has no embedding: characteristic curves exist only for "
            "embedding-based methods (curves:tsne, curves:pca, curves:isomap)"
        )
    curves = np.asarray(curves, dtype=float)
    n_frames, n_dims = curves.shape
    # A long clip: a wider figure, thinner lines and smaller key dots, so that the dots do not
    # hide the curves. The legend is outside the axes, on the right, on every clip: the curves
    # fill the axes, and inside it covered their extrema (keys among them) at one end or the other.
    long = n_frames > 1000 or len(ex.key_rows) > 40
    ax = _target_axes(ax, fig, (14, 4.5) if long else (10, 4))
    x, xlabel = _frame_axis(ex, n_frames, time)
    keys = _keys(ex)
    emb = _embedding_label(ex.embedding_name)
    if show_raw and ex.Y is not None and ex.curves is not None:
        for d in range(n_dims):
            ax.plot(x, ex.Y[:, d], color=CURVE_COLORS[d % 3], lw=0.6, alpha=0.3, label="unsmoothed" if d == 0 else None)
    for d in range(n_dims):
        ax.plot(x, curves[:, d], color=CURVE_COLORS[d % 3], lw=1.0 if long else 1.6, label=f"{emb} {d + 1}")
    kx = np.repeat(x[keys], n_dims)
    ky = curves[keys].reshape(-1)
    ax.scatter(
        kx,
        ky,
        s=6 if long else 18,
        color=KEY_COLOR,
        zorder=5,
        edgecolors="none" if long else "white",
        linewidths=0.5,
        label=f"key frames ({len(keys)})",
        gid="keys",
    )
    ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"{emb} coordinate (arbitrary units)")
    ax.set_title(f"Characteristic curves: {_describe(ex)}\n{len(keys)} keys of {n_frames} frames")
    ax.set_xlim(x[0], x[-1])
    _legend(ax, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize="small", borderaxespad=0.0)
    ax.grid(alpha=0.25)
    _fit_texts(ax.figure)
    return ax


# --------------------------------------------------------------------------- manifold


def plot_manifold(ex, *, ax=None, fig=None, smoothed=False, label_keys=True):
    """The 3-D embedded trajectory coloured by time, key frames marked (Figures 11-19).

    Parameters
    ----------
    ex : extraction
        Needs ``Y`` (n_frames, 3) (or ``curves``), ``keys``.
    ax : matplotlib 3-D Axes, optional
    fig : matplotlib Figure, optional
    smoothed : bool
        Draw the smoothed ``curves`` instead of the raw embedding ``Y``.
    label_keys : bool
        Write the file frame number beside each key (skipped when there are over 40 keys).

    Returns
    -------
    mpl_toolkits.mplot3d.axes3d.Axes3D
        The key frames are one scatter artist with ``gid="keys"`` (n_keys points).
    """
    Y = ex.curves if (smoothed and ex.curves is not None) else (ex.Y if ex.Y is not None else ex.curves)
    if Y is None:
        raise ValueError(f"method {ex.method!r} has no embedding, so there is no manifold to draw")
    Y = np.asarray(Y, dtype=float)
    if Y.shape[1] < 3:
        Y = np.concatenate([Y, np.zeros((Y.shape[0], 3 - Y.shape[1]))], axis=1)
    _matplotlib()
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    new_fig = ax is None
    ax = _target_axes(ax, fig, (7, 6), projection="3d")
    n_frames = Y.shape[0]
    frames = ex.start + np.arange(n_frames)
    segs = np.stack([Y[:-1, :3], Y[1:, :3]], axis=1)
    lc = Line3DCollection(segs, cmap="viridis", linewidths=1.4)
    lc.set_array(frames[:-1].astype(float))
    ax.add_collection(lc)
    keys = _keys(ex)
    ax.scatter(
        Y[keys, 0],
        Y[keys, 1],
        Y[keys, 2],
        s=22,
        color=KEY_COLOR,
        depthshade=False,
        edgecolors="white",
        linewidths=0.5,
        label=f"key frames ({len(keys)})",
        gid="keys",
    )
    ax.scatter(*Y[0, :3], s=50, marker="^", color="#2ca02c", depthshade=False, label=f"start (frame {frames[0]})")
    ax.scatter(*Y[-1, :3], s=50, marker="s", color="black", depthshade=False, label=f"end (frame {frames[-1]})")
    if label_keys and len(keys) <= 40:
        for k in keys:
            ax.text(Y[k, 0], Y[k, 1], Y[k, 2], f" {frames[k]}", fontsize=6, color="#7a1010")
    lo, hi = Y[:, :3].min(axis=0), Y[:, :3].max(axis=0)
    pad = 0.05 * np.maximum(hi - lo, 1e-9)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_zlim(lo[2] - pad[2], hi[2] + pad[2])
    emb = _embedding_label(ex.embedding_name)
    ax.set_xlabel(f"{emb} 1")
    ax.set_ylabel(f"{emb} 2")
    ax.set_zlabel(f"{emb} 3")
    which = "smoothed curves" if Y is ex.curves else "embedding"
    ax.set_title(f"Manifold ({which}): {_describe(ex)}")
    cb = ax.figure.colorbar(lc, ax=ax, shrink=0.6, pad=0.1)
    cb.set_label("frame (file index)")
    _legend(ax, loc="upper left", fontsize="small", framealpha=0.85)
    if new_fig:
        ax.view_init(elev=22, azim=-60)
    _fit_texts(ax.figure)
    return ax
