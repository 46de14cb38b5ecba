"""The paper's figures (2-25) and a few of our own, drawn with matplotlib, by figure family.

matplotlib is a core dependency (the paper's figures are part of the main job), imported only
when a function is called, so ``import keyposes`` never pulls it in; :func:`require` checks
for it before any work. Figures are plain :class:`matplotlib.figure.Figure`
objects (not pyplot-managed), so making hundreds of them leaks nothing and needs no display;
pass one to :func:`save`.

Every function takes a :class:`keyposes.result.Extraction` (or a
:class:`keyposes.comparison.Comparison`, or a list of them). Frame numbers on every axis are
*file* frame numbers (``Extraction.frames``), the numbers the JSON record and the HTML player
show; the arrays are indexed by clip row (``Extraction.key_rows`` for the keys).

Families: :mod:`~keyposes.plot.curves` (curves, manifold), :mod:`~keyposes.plot.poses`,
:mod:`~keyposes.plot.errors` (errors over time, error curves), :mod:`~keyposes.plot.bars`
(compression, MAE), :mod:`~keyposes.plot.contacts` (feet); colours and labels in :mod:`~keyposes.plot._style`.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

from keyposes.io._atomic import atomic_write_bytes
from keyposes.plot._style import SAVE_FORMATS, method_label
from keyposes.plot._style import _matplotlib as require
from keyposes.plot.bars import plot_compression, plot_mae
from keyposes.plot.contacts import plot_contacts
from keyposes.plot.curves import plot_curves, plot_manifold
from keyposes.plot.errors import plot_error_curves, plot_errors
from keyposes.plot.poses import MAX_POSES, plot_poses

__all__ = [
    "KINDS",
    "MAX_POSES",
    "SAVE_FORMATS",
    "method_label",
    "plot_compression",
    "plot_contacts",
    "plot_curves",
    "plot_error_curves",
    "plot_errors",
    "plot_mae",
    "plot_manifold",
    "plot_poses",
    "require",
    "save",
]


def save(fig, path, *, dpi=120):
    """Write a figure atomically (to a temporary file beside ``path``, then rename).

    Parameters
    ----------
    fig : matplotlib Figure or Axes
        An Axes is saved through its figure.
    path : str or Path
        Ending in ``.png``, ``.svg`` or ``.pdf``; the format follows the suffix.
    dpi : int
        Resolution of raster output.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        For any other suffix (nothing is written).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SAVE_FORMATS:
        raise ValueError(f"cannot save a figure as {path.name!r}: the suffix must be one of {', '.join(SAVE_FORMATS)}")
    figure = getattr(fig, "figure", fig) if not hasattr(fig, "savefig") else fig
    buf = io.BytesIO()
    figure.savefig(buf, format=suffix[1:], dpi=dpi, metadata=_metadata(suffix))
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(path, buf.getvalue())


def _metadata(suffix):
    # Reproducible files: no creation dates in SVG/PDF.
    if suffix == ".svg":
        return {"Date": None}
    if suffix == ".pdf":
        return {"CreationDate": None}
    return None


KINDS: dict[str, Callable[..., Any]] = {
    "curves": plot_curves,
    "manifold": plot_manifold,
    "poses": plot_poses,
    "errors": plot_errors,
    "compression": plot_compression,
    "mae": plot_mae,
    "contacts": plot_contacts,
}
"""Figure kind name -> function, for the CLI. ``compression`` and ``mae`` take a list of
comparisons; the others take one extraction (``errors`` also an optional comparison)."""
