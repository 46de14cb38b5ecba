"""What an embedding is (:class:`Embedding`, one entry of :data:`keyposes.embedding.EMBEDDINGS`)
and what every embedding run shares: the checks of the frames and of the options, the BLAS
limit, the standardisation and the re-centring.

The entries' own modules (:mod:`._tsne`, :mod:`._classic`) and :mod:`.subsample` import this
one, never the package's door, so that no import runs in a circle.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from keyposes.errors import SettingsError
from keyposes.options import Option, check, table

__all__ = ["Embedding", "Progress", "check_frames", "check_size", "integer", "merged", "number", "run"]

Progress = Callable[[int, int], Any]


@dataclass(frozen=True)
class Embedding:
    """One entry of the embedding registry.

    Attributes
    ----------
    run : callable
        ``run(X, n_components, random_state, progress, **settings) -> Y``: the back end, on
        frames already checked (and standardised when asked), inside the one-thread BLAS limit.
        ``settings`` are the defaults with the options given, less :data:`SUBSAMPLE_OPTIONS`
        and ``standardize``.
    options : tuple of Option
        Its options, declared (:class:`keyposes.options.Option`: type, range or choices, default,
        unit, help, CLI flag; ``standardize`` included), checked by :func:`keyposes.options.check`;
        the CLI's option groups and ``docs/options.md`` are made from them.
    label : str
        The name people read (``"t-SNE"``).
    check : callable, optional
        ``check(settings)`` raises ``SettingsError`` for values that cannot work together (what
        one row of the table cannot say).
    extra_options : tuple of str
        Options left out of :attr:`defaults` (given or not, they are not recorded as set).
    record : callable, optional
        ``record(settings) -> settings`` made JSON-ready (e.g. an array recorded as ``"array"``).
    reports_progress : bool
        ``run`` calls ``progress`` during the work (else it is called once, with ``(1, 1)``).
    threads_option : str, optional
        The option that sets its threads, which a batch sets to 1 (one clip per worker).
    subsamples : bool
        It takes the options of :mod:`keyposes.embedding.subsample` (embed every k-th frame).
    min_frames : int
        The fewest frames it takes besides more frames than output dimensions.
    libraries : tuple of str
        The modules it computes with, imported before BLAS is limited to one thread.
    frames_note : str
        Said when a subsampling option is given to it (e.g. its own bound on the frames).
    summary : str
        A few words for the title of its option group in ``--help``.
    """

    run: Callable[..., np.ndarray]
    options: tuple[Option, ...]
    label: str
    check: Callable[[dict[str, Any]], None] | None = None
    extra_options: tuple[str, ...] = ()
    record: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    reports_progress: bool = False
    threads_option: str | None = None
    subsamples: bool = False
    min_frames: int = 0
    libraries: tuple[str, ...] = ()
    frames_note: str = ""
    summary: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", table(self.options))

    @property
    def defaults(self) -> dict[str, Any]:
        """Every option and its default, but :attr:`extra_options`: what is recorded beside results."""
        return {o.name: o.default for o in self.options if o.name not in self.extra_options}


def number(settings: Mapping[str, Any], name: str) -> float:
    """``settings[name]`` as a float, or a ``SettingsError`` naming it."""
    value = settings[name]
    try:
        return float(value)
    except (TypeError, ValueError):
        raise SettingsError(f"{name} must be a number, got {value!r}") from None


def integer(settings: Mapping[str, Any], name: str) -> int:
    """``settings[name]`` as an int (a whole float too), or a ``SettingsError`` naming it."""
    value = settings[name]
    n = number(settings, name)
    if not np.isfinite(n) or n != int(n):
        raise SettingsError(f"{name} must be a whole number, got {value!r}")
    return int(n)


def merged(entry: Embedding, name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The defaults of ``entry`` with ``options``, checked (``SettingsError`` for an unknown
    option or a value that cannot work)."""
    allowed = {o.name for o in entry.options}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise SettingsError(f"unknown option(s) {', '.join(unknown)} for {name!r}; known: {', '.join(sorted(allowed))}")
    settings = {**entry.defaults, **options}
    check(entry.options, settings, owner=f"embedding {name!r}")
    if entry.check is not None:
        entry.check(settings)
    return settings


def check_frames(X) -> np.ndarray:
    """``X`` as float64 of shape (n_frames, n_features), finite, or a ``ValueError``."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must have shape (n_frames, n_features), got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values; fill or drop them before embedding")
    return X


def check_size(entry: Embedding, X: np.ndarray, n_components: int) -> None:
    """Refuse too few frames for ``entry`` (``SettingsError``) or no features (``ValueError``)."""
    n_frames, need = X.shape[0], max(int(n_components) + 1, entry.min_frames)
    if n_frames < need:
        frames = "1 frame is" if n_frames == 1 else f"{n_frames} frames are"
        raise SettingsError(f"{frames} too few for a {n_components}-D {entry.label} embedding (needs at least {need})")
    if X.shape[1] == 0:
        raise ValueError("X has no features (0 columns): nothing to embed")


def run(
    entry: Embedding,
    X: np.ndarray,
    n_components: int,
    random_state: int | None,
    progress: Progress | None,
    settings: Mapping[str, Any],
    skip: tuple[str, ...] = (),
) -> np.ndarray:
    """``entry.run`` on checked frames: standardised if asked, BLAS on one thread, each column
    re-centred to mean 0. ``skip``: options of ``settings`` that are not the back end's."""
    settings = {k: v for k, v in settings.items() if k not in skip}
    if settings.pop("standardize", False):
        X = _standardize(X)
    # BLAS on one thread: a multi-threaded SVD or product sums in another order, and t-SNE
    # amplifies the last bits into other keys. With it, an embedding is the same in this
    # process, in worker processes and on Dask workers (which set OMP_NUM_THREADS=1).
    from threadpoolctl import threadpool_limits

    # threadpoolctl limits only the BLAS libraries already loaded: load every one the back ends
    # use first (scipy's and numpy's OpenBLAS through scikit-learn, openTSNE), else one loaded
    # inside the block runs on every core, and the keys depend on what was imported before.
    for module in entry.libraries:
        importlib.import_module(module)
    with threadpool_limits(limits=1, user_api="blas"):
        Y = entry.run(X, n_components, random_state, progress, **settings)
    if not entry.reports_progress and progress is not None:
        progress(1, 1)
    Y = np.asarray(Y, dtype=np.float64)
    # Mean 0 per coordinate is what makes "crossing the x-axis" meaningful; the reference
    # t-SNE code re-centres every iteration, which (the objective being translation
    # invariant) is the same as re-centring once at the end.
    return Y - Y.mean(axis=0)


def _standardize(X: np.ndarray) -> np.ndarray:
    std = X.std(axis=0)
    # A constant column carries no information; dividing by 1 keeps it at 0, not NaN.
    return (X - X.mean(axis=0)) / np.where(std > 0, std, 1.0)
