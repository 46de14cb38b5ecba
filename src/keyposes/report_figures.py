"""The figures of the HTML report as PNG data URIs with their titles and captions (plain
text: :mod:`keyposes.report` escapes them where it writes them)."""

from __future__ import annotations

import base64
import io

from keyposes.result import Extraction

__all__ = ["P99_DEFINITION", "clip_figures", "dataset_figures"]

P99_DEFINITION = (
    "pos. p99: the 99th percentile of the distance between original and rebuilt positions over "
    "every joint (marker) in every frame used"
)
"""The one definition of the position p99 (``Errors.position_p99_cm``), stated beside every
table and figure that shows it."""


def _png_data_uri(fig, dpi=90) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _rebuild_words(ex: Extraction) -> str:
    """How the positions of ``ex`` were rebuilt, in words."""
    from keyposes.reconstruction import describe_mode

    return describe_mode(ex.result.settings.rebuild, skeleton=ex.clip.skeleton is not None) + " between keys"


def clip_figures(clip, *, max_poses: int) -> list[tuple[str, str, str]]:
    """(title, caption, data URI) per figure of one clip of the report (``clip.ex``, its
    extraction; ``clip.comparison``, its comparison or None)."""
    from keyposes import plot

    out = []
    ex = clip.ex
    point = "marker" if ex.result.format == "c3d" else "joint"
    if ex.Y is not None or ex.curves is not None:
        ax = plot.plot_curves(ex)
        out.append(
            (
                "Characteristic curves",
                "The smoothed embedded coordinates over time (faint: unsmoothed); "
                "red dots mark the key frames on each curve (the paper's Figures 2-10).",
                _png_data_uri(ax.figure),
            )
        )
        ax = plot.plot_manifold(ex)
        out.append(
            (
                "Manifold",
                "The 3-D embedded trajectory coloured by frame; red dots are the key frames (Figures 11-19).",
                _png_data_uri(ax.figure),
            )
        )
    if ex.clip.positions_known:
        ax = plot.plot_poses(ex, max_poses=max_poses)
        n_keys = len(ex.keys)
        shown = (
            f"all {n_keys} keys"
            if n_keys <= max_poses
            else f"{max_poses} of the {n_keys} keys, spread evenly over the whole clip (choose how many with "
            "--max-poses)"
        )
        what = "Stick figures" if ex.parents is not None else "The markers"
        out.append(
            (
                "Key poses",
                f"{what} of {shown} in a fixed camera, spaced along the root path (Figures 20-23).",
                _png_data_uri(ax.figure),
            )
        )
    fig = plot.plot_errors(ex, clip.comparison)
    out.append(
        (
            "Rebuild error",
            "Per-frame error of the rebuilt clip: channels rebuilt by linear interpolation "
            f"between keys (the paper's), {point} positions (cm, mean over the {point}s of each frame) by "
            f"{_rebuild_words(ex)}; the title's p99 is the one of the tables ({P99_DEFINITION})"
            + (
                "; bottom: the paper's MAE against the number of keys for every method, the optimum dashed."
                if clip.comparison
                else "."
            ),
            _png_data_uri(fig),
        )
    )
    return out


def dataset_figures(clips) -> list[tuple[str, str, str]]:
    """(title, caption, data URI) per figure over every clip of the report."""
    from keyposes import plot

    items = [c.comparison if c.comparison is not None else c.ex for c in clips]
    out = []
    ax = plot.plot_compression(items)
    out.append(
        (
            "Compression ratio",
            "Key frames as a share of the frames used, by clip and method (Figure 24).",
            _png_data_uri(ax.figure),
        )
    )
    if any(c.comparison is not None for c in clips):
        fig = plot.plot_mae(items)
        out.append(
            (
                "Mean absolute error by method",
                "The paper's MAE of the rebuilt clip for each method, one panel per clip (Figure 25).",
                _png_data_uri(fig),
            )
        )
    return out
