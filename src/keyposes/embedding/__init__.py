"""Low-dimensional embeddings of a clip's frames: one registry, one door.

Every method maps a feature matrix ``X`` of shape ``(n_frames, n_features)`` to
``Y`` of shape ``(n_frames, n_components)`` whose columns each have mean 0, so that the
paper's "crossings of the x-axis" of each coordinate over time are well defined.

:data:`EMBEDDINGS` maps a name to its :class:`~keyposes.embedding._protocol.Embedding`: the
run, its defaults and checks, and what it can do (report progress, a threads option, embed
every k-th frame of a long take), read as attributes, never by name. :func:`embed` is the way
in. The back ends: t-SNE, the paper's (:mod:`._tsne`, with long takes in :mod:`.subsample` and
the progress bar in :mod:`.progress`), and PCA and Isomap (:mod:`._classic`).

Adding an embedding: a module in this package with an ``Embedding(...)`` entry, and one line
in :data:`EMBEDDINGS`.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from types import MappingProxyType
from typing import Any

import numpy as np

from keyposes.embedding import _classic, _protocol, _tsne, subsample
from keyposes.embedding._classic import ISOMAP_DEFAULTS, PCA_DEFAULTS
from keyposes.embedding._protocol import Embedding, Progress
from keyposes.embedding._tsne import TSNE_DEFAULTS
from keyposes.embedding.subsample import SUBSAMPLE_OPTIONS, tsne_stride
from keyposes.errors import SettingsError

__all__ = [
    "BUILT_IN",
    "EMBEDDINGS",
    "ISOMAP_DEFAULTS",
    "LABELS",
    "PCA_DEFAULTS",
    "TSNE_DEFAULTS",
    "Embedding",
    "Progress",
    "embed",
    "embedding",
    "embedding_params",
    "min_frames",
    "tsne_stride",
    "using",
]

#: The embeddings, by name; the first is the default (the paper's).
EMBEDDINGS: dict[str, Embedding] = {
    "tsne": _tsne.TSNE,
    "pca": _classic.PCA,
    "isomap": _classic.ISOMAP,
}
#: The registry as the package ships it (a worker process starts with these).
BUILT_IN: Mapping[str, Embedding] = MappingProxyType(dict(EMBEDDINGS))
#: The names people read, by embedding.
LABELS = {name: e.label for name, e in EMBEDDINGS.items()}


#: Entries that answer for their names before :data:`EMBEDDINGS`, in this context only (:func:`using`).
_USING: ContextVar[Mapping[str, Embedding]] = ContextVar("keyposes_embeddings_using", default=MappingProxyType({}))


@contextmanager
def using(entries: Mapping[str, Embedding]) -> Iterator[None]:
    """While the block runs, ``entries`` answer for their names (before :data:`EMBEDDINGS`), in
    this thread or task only; the registry itself is never changed (how a batch worker runs an
    embedding its parent registered at run time)."""
    token = _USING.set(MappingProxyType({**_USING.get(), **entries}))
    try:
        yield
    finally:
        _USING.reset(token)


def embedding(method: str) -> Embedding:
    """The registry entry of ``method``, or a ``SettingsError`` listing the choices."""
    entry = _USING.get().get(method)
    if entry is not None:
        return entry
    try:
        return EMBEDDINGS[method]
    except KeyError:
        raise SettingsError(f"unknown embedding {method!r}; choose one of {', '.join(EMBEDDINGS)}") from None


def embedding_params(method: str = "tsne", *, n_components: int = 3, **options) -> dict[str, Any]:
    """The complete settings ``embed(X, method, n_components=..., **options)`` would use.

    For recording beside results (JSON-friendly: an array ``initialization`` is recorded
    as ``"array"``). ``progress`` is accepted and left out.

    Returns
    -------
    dict
        ``{"method": ..., "n_components": ..., <every setting of that method>}``.

    Raises
    ------
    ValueError
        For an unknown method, option or option value, as :func:`embed` would.
    """
    options = {k: v for k, v in options.items() if k != "progress"}
    settings = _settings(method, options)
    record = embedding(method).record
    if record is not None:
        settings = record(settings)
    return {"method": method, "n_components": int(n_components), **settings}


def _settings(method: str, options: dict) -> dict[str, Any]:
    entry = embedding(method)
    subsampling = sorted(set(options) & set(SUBSAMPLE_OPTIONS)) if not entry.subsamples else []
    if subsampling:
        owners = " and ".join(e.label for e in EMBEDDINGS.values() if e.subsamples)
        raise SettingsError(
            f"{' and '.join(subsampling)} ({owners} on every k-th frame; --tsne-stride, --tsne-max-frames) "
            f"is a {owners} option; {entry.label} embeds every frame{entry.frames_note}"
        )
    return _protocol.merged(entry, method, options)


def min_frames(method: str = "tsne", n_components: int = 3) -> int:
    """The fewest frames ``embed(X, method, n_components=...)`` accepts.

    More frames than output dimensions for every method; t-SNE also needs at least 5 (its
    perplexity, lowered to ``(n_frames - 1) / 3`` on short clips, is then above 1).
    """
    return max(int(n_components) + 1, embedding(method).min_frames)


def embed(
    X,
    method: str = "tsne",
    *,
    n_components: int = 3,
    random_state: int | None = 0,
    progress: Progress | None = None,
    **options,
) -> np.ndarray:
    """Embed the frames of a clip in ``n_components`` dimensions.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
        One row per frame, e.g. ``clip.feature_matrix("channels")`` (degrees and file
        length units, mixed). Not modified.
    method : str
        A key of :data:`EMBEDDINGS` (``"tsne"``, ``"pca"``, ``"isomap"``).
    n_components : int, default 3
        Output dimensions (the paper uses 3).
    random_state : int or None, default 0
        Seed. With the same ``random_state`` the t-SNE result is bitwise identical; with
        1 and 2 threads (``n_jobs``) it was identical to the bit too, on the sample walk and
        on CMU 13_29 (docs/method.md; a test checks it on a short clip). PCA and Isomap are
        deterministic.
    progress : callable(iteration, n_iterations) or None, default None
        Called during long computations: for t-SNE with ``(0, max_iter)`` when the
        optimisation starts (affinities done), after 10 iterations, every ``progress_every``
        iterations and with ``(max_iter, max_iter)`` at its end (see
        :class:`keyposes.embedding.progress.TsneProgress` for a bar with an ETA); PCA and Isomap
        call it once, with ``(1, 1)``. ``None`` (the library default) is quiet.
    **options
        Method settings overriding :data:`TSNE_DEFAULTS`, :data:`PCA_DEFAULTS` or
        :data:`ISOMAP_DEFAULTS`. Common to all: ``standardize`` (bool, default False):
        scale each column to unit variance first. The paper embeds the raw channels, where
        root translation (file length units) and rotations (degrees) are weighted by their
        numeric ranges; standardising weights every channel equally instead (constant
        columns are left at 0).

        t-SNE: ``perplexity``; ``initial_dims`` (PCA pre-reduction, ``None`` for none);
        ``early_exaggeration`` and ``early_exaggeration_iter`` (iterations at the start);
        ``max_iter`` (total iterations, early exaggeration included, as in MATLAB and
        scikit-learn; note openTSNE's own ``n_iter`` excludes it); ``learning_rate`` (openTSNE
        units, or ``"auto"`` for openTSNE's n_frames / exaggeration);
        ``initial_momentum``, ``final_momentum``, ``momentum_switch_iter``; ``min_gain``;
        ``theta`` (Barnes-Hut accuracy); ``neighbors`` (``"exact"`` or openTSNE's
        ``"annoy"``/``"pynndescent"``/``"auto"``); ``n_jobs`` (threads; default None:
        every core from 2,000 frames, one below);
        ``initialization`` (``"pca"`` default, ``"random"``, or an array of shape
        (n_frames, n_components)); ``progress_every``; for long takes ``stride`` (default 1,
        the full run: t-SNE on every ``stride``-th frame and the last, the others placed by
        interpolation in time, as :func:`keyposes.embedding.subsample.embed_subsampled`) or
        ``max_frames`` (the smallest stride that embeds at most that many frames; see
        :func:`~keyposes.embedding.subsample.tsne_stride`).

        Isomap: ``n_neighbors`` (default 10), ``max_fit_frames`` (default 2000),
        ``n_jobs``.

    Returns
    -------
    Y : ndarray of shape (n_frames, n_components), float64
        The embedding, each column re-centred to mean 0.

    Raises
    ------
    ValueError
        For an unknown method or option, an option value the method cannot use (a
        non-positive perplexity, fewer total iterations than early-exaggeration ones, ...),
        or too few frames (see :func:`min_frames`). Short clips lower the t-SNE perplexity to
        ``(n_frames - 1) / 3``, its PCA pre-reduction to ``n_frames - 1`` dimensions and the
        Isomap ``n_neighbors`` to the number of fitted frames minus one.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).normal(size=(50, 6))
    >>> Y = embed(X, "pca")
    >>> Y.shape, bool(np.allclose(Y.mean(axis=0), 0))
    ((50, 3), True)
    """
    entry = embedding(method)
    X = _protocol.check_frames(X)
    n_components = int(n_components)
    if n_components < 1:
        raise SettingsError("n_components must be at least 1")
    settings = _settings(method, options)
    _protocol.check_size(entry, X, n_components)
    if entry.subsamples:
        stride = tsne_stride(X.shape[0], settings["stride"], settings["max_frames"])
        if stride > 1:
            rest = {k: v for k, v in options.items() if k not in SUBSAMPLE_OPTIONS}
            return subsample.embed_subsampled(
                X, stride=stride, n_components=n_components, random_state=random_state, progress=progress, **rest
            )
    return _protocol.run(entry, X, n_components, random_state, progress, settings, skip=SUBSAMPLE_OPTIONS)
