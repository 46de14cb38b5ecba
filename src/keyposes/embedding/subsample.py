"""The paper's t-SNE on long takes in bounded time: embed every k-th frame, place the rest.

Barnes-Hut t-SNE costs about ``n log n`` per iteration and its exact-neighbour affinities
``n^2``: 34 s for the 4,592 frames of CMU 13_29, about 30 minutes for 100,000 frames. Its
characteristic curves, though, are smoothed over 0.025 s and their keys are at least
0.15 s apart, so a 120 fps take sampled at 30-60 Hz still carries every feature the
method keys on. :func:`embed_subsampled` therefore

1. runs t-SNE (:mod:`keyposes.embedding._tsne`: the paper's settings and full schedule, or any
   t-SNE option given) on frames ``0, k, 2k, ...`` and the last frame;
2. places every other frame by linear interpolation in time between its two embedded
   neighbours, which is exact at the embedded frames and keeps the curves as smooth as
   the full run's (placing frames one by one by optimisation, as openTSNE's ``transform``
   does, gives each a small independent error, i.e. jitter along the curves, which is
   what the curves method would turn into extra extrema).

The cost falls by about ``k`` (a little more, the affinities being quadratic). Its effect on
the keys, the count and the errors against the full run on the CMU clips is measured by
``benchmarks/tsne_long.py`` and quoted in ``docs/method.md`` ("Long takes").
"""

from __future__ import annotations

import math

import numpy as np

from keyposes.embedding import _protocol, _tsne
from keyposes.embedding._protocol import Progress
from keyposes.errors import SettingsError

__all__ = ["SUBSAMPLE_OPTIONS", "embed_subsampled", "frames_embedded", "stride_for", "subsample_rows", "tsne_stride"]

#: The options of the embeddings that subsample (``Embedding.subsamples``): the stride, or the
#: most frames embedded (which chooses the stride).
SUBSAMPLE_OPTIONS = ("stride", "max_frames")


def stride_for(n_frames: int, max_frames: int) -> int:
    """The smallest stride that embeds at most ``max_frames`` frames (at least 1).

    Parameters
    ----------
    n_frames : int
        Frames of the take.
    max_frames : int
        The most frames to give t-SNE (the rest are placed).
    """
    if max_frames < 2:
        raise ValueError(f"max_frames must be at least 2, got {max_frames}")
    return max(1, math.ceil((n_frames - 1) / (max_frames - 1)))


def tsne_stride(n_frames: int, stride: int = 1, max_frames: int | None = None) -> int:
    """The stride t-SNE runs at on ``n_frames`` frames: ``stride``, or with ``max_frames`` the
    smallest one that embeds at most that many (:func:`stride_for`).

    Examples
    --------
    >>> tsne_stride(4592, 4), tsne_stride(4592, max_frames=1000), tsne_stride(300, max_frames=1000)
    (4, 5, 1)
    """
    if max_frames is None:
        return int(stride)
    return stride_for(int(n_frames), int(max_frames))


def frames_embedded(n_frames: int, options) -> int:
    """How many of ``n_frames`` frames an embedding with ``options`` (its ``stride`` or
    ``max_frames``, as :data:`SUBSAMPLE_OPTIONS`) gives to t-SNE.

    Examples
    --------
    >>> frames_embedded(343, {}), frames_embedded(343, {"stride": 4}), frames_embedded(343, {"max_frames": 200})
    (343, 87, 172)
    """
    stride = tsne_stride(n_frames, options.get("stride") or 1, options.get("max_frames"))
    return len(subsample_rows(n_frames, stride))


def subsample_rows(n_frames: int, stride: int) -> np.ndarray:
    """Rows embedded at ``stride``: ``0, stride, 2 stride, ...`` and always the last one, int64."""
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    rows = np.arange(0, n_frames, stride, dtype=np.int64)
    if rows[-1] != n_frames - 1:
        rows = np.append(rows, n_frames - 1)
    return rows


def embed_subsampled(
    X,
    *,
    stride: int,
    n_components: int = 3,
    random_state: int | None = 0,
    progress: Progress | None = None,
    **options,
) -> np.ndarray:
    """t-SNE of every ``stride``-th frame, the other frames placed by interpolation in time.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
        As for :func:`keyposes.embedding.embed`.
    stride : int
        1 is the full run (exactly ``embed(X, "tsne", ...)``); 2 to 4 keep a 120 fps take
        at 30-60 Hz. See :func:`stride_for` to bound the frames embedded.
    n_components, random_state, progress, **options
        As for :func:`keyposes.embedding.embed` with ``method="tsne"``.

    Returns
    -------
    Y : ndarray of shape (n_frames, n_components), float64
        Columns re-centred to mean 0, like every embedding.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must have shape (n_frames, n_features), got shape {X.shape}")
    stride = int(stride)
    if stride == 1:
        return _embed(X, n_components, random_state, progress, options)
    if not isinstance(options.get("initialization", "pca"), str):
        raise SettingsError(
            "an initialization array needs the full run (stride 1): it has one row per "
            f"frame, and stride {stride} embeds every {stride}th frame only"
        )
    n = X.shape[0]
    rows = subsample_rows(n, stride)
    Y_sub = _embed(X[rows], n_components, random_state, progress, options)
    t = np.arange(n, dtype=np.float64)
    Y = np.empty((n, Y_sub.shape[1]))
    for d in range(Y_sub.shape[1]):
        Y[:, d] = np.interp(t, rows.astype(np.float64), Y_sub[:, d])
    return Y - Y.mean(axis=0)


def _embed(X, n_components: int, random_state: int | None, progress: Progress | None, options) -> np.ndarray:
    """t-SNE of every row of ``X`` (as ``embed(X, "tsne", ...)`` with stride 1)."""
    entry = _tsne.TSNE
    X = _protocol.check_frames(X)
    n_components = int(n_components)
    if n_components < 1:
        raise SettingsError("n_components must be at least 1")
    settings = _protocol.merged(entry, "tsne", options)
    _protocol.check_size(entry, X, n_components)
    if tsne_stride(X.shape[0], settings["stride"], settings["max_frames"]) != 1:
        raise SettingsError("embed_subsampled takes its stride as an argument, not as an option")
    return _protocol.run(entry, X, n_components, random_state, progress, settings, skip=SUBSAMPLE_OPTIONS)
