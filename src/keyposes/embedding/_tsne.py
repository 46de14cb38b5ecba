"""t-SNE, the paper's embedding: its settings (the reference MATLAB schedule, in openTSNE
units), their checks, and the run on openTSNE with progress reports.

The settings are those of the reference implementation the paper ran (van der Maaten's MATLAB
``tsne.m`` / ``tsne_p.m``, on MATLAB 7.12, which predates MATLAB's own ``tsne``), translated to
openTSNE; see :data:`TSNE_DEFAULTS` and ``docs/method.md``. Long takes are embedded on every
k-th frame by :mod:`keyposes.embedding.subsample`.
"""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Any

import numpy as np

from keyposes.embedding._protocol import Embedding, Progress
from keyposes.errors import SettingsError
from keyposes.options import Option

__all__ = ["MIN_FRAMES", "OPTIONS", "TSNE", "TSNE_DEFAULTS", "TSNE_THREADS_MIN_FRAMES", "check", "run", "tsne_threads"]

# t-SNE below this many frames is not meaningful: the perplexity is lowered to
# (n_frames - 1) / 3 on short clips, which at 4 frames is 1 (each frame's affinities all on
# its single nearest neighbour); 5 frames give perplexity 4/3.
MIN_FRAMES = 5

#: The paper-faithful t-SNE settings (openTSNE units), the defaults of ``embed(X, "tsne")``,
#: declared as a table (:class:`keyposes.options.Option`).
#:
#: ``perplexity`` 30 and 3 output dimensions are the paper's. The optimiser schedule is the
#: reference MATLAB code's (``tsne_p.m``): early exaggeration x4 for the first 100 iterations,
#: momentum 0.5 until iteration 250 then 0.8, 1000 iterations in all, learning rate 500 with
#: adaptive gains (minimum gain 0.01). openTSNE's gradient omits the constant factor 4 of
#: the exact t-SNE gradient (checked numerically), so MATLAB's learning rate 500 is 2000 here.
#: ``initial_dims`` 30 is the reference code's PCA pre-reduction. Departures, each because
#: it makes the result reproducible or feasible rather than different in kind: PCA
#: initialisation (MATLAB draws N(0, 1e-4) at random; openTSNE's PCA start is scaled to the
#: same standard deviation 1e-4), Barnes-Hut gradients with ``theta`` 0.5 (MATLAB is exact,
#: O(N^2): 440 s on 13_29) and exact nearest neighbours for the sparse affinities.
OPTIONS = (
    Option("perplexity", "float", 30.0, "perplexity (the paper's)", low=0, closed="neither", flag="--perplexity"),
    Option(
        "initial_dims",
        "int",
        30,
        "PCA pre-reduction to this many dimensions (None: none)",
        low=1,
        none=True,
        what="the PCA pre-reduction",
        rule="at least 1, or None for none",
    ),
    Option(
        "early_exaggeration",
        "float",
        4.0,
        "early exaggeration factor",
        low=0,
        closed="neither",
        flag="--early-exaggeration",
    ),
    Option(
        "early_exaggeration_iter",
        "int",
        100,
        "iterations of early exaggeration",
        low=0,
        what="iterations of early exaggeration",
        flag="--early-exaggeration-iter",
    ),
    Option("initial_momentum", "float", 0.5, "momentum until momentum_switch_iter", low=0, high=1, closed="left"),
    Option("final_momentum", "float", 0.8, "momentum from momentum_switch_iter on", low=0, high=1, closed="left"),
    Option("momentum_switch_iter", "int", 250, "the iteration the momentum switches at", low=0),
    Option(
        "max_iter",
        "int",
        1000,
        "iterations in all, early exaggeration included",
        low=0,
        what="total iterations",
        flag="--max-iter",
    ),
    Option(
        "learning_rate",
        "float",
        2000.0,
        "learning rate, openTSNE units (MATLAB's 500), or 'auto' (openTSNE's n_frames / exaggeration)",
        low=0,
        closed="neither",
        choices=("auto",),
        rule="a positive number or 'auto'",
        flag="--learning-rate",
    ),
    Option("min_gain", "float", 0.01, "the smallest adaptive gain", low=0, high=1, closed="left"),
    Option("theta", "float", 0.5, "Barnes-Hut accuracy (0: exact gradients)", low=0, what="Barnes-Hut accuracy"),
    Option(
        "neighbors",
        "any",
        "exact",
        "nearest neighbours of the affinities: exact, or openTSNE's annoy, pynndescent or auto",
    ),
    # None: every core from TSNE_THREADS_MIN_FRAMES frames, one thread below (see tsne_threads).
    # The number of threads changes nothing in the result: measured, the same embedding to the
    # bit with 1 and 2 threads (tests/embedding/test_tsne_threads.py; the sample walk and 13_29, docs/method.md)
    Option(
        "n_jobs",
        "int",
        None,
        "t-SNE threads, -1 for every core (none: every core from 2,000 frames, one "
        "below); the keys do not change with it (measured: neither does the embedding, docs/method.md)",
        none=True,
        refuse=(0,),
        rule="not be 0: give the number of threads, -1 for all cores, or None",
        flag="--n-jobs",
    ),
    Option(
        "standardize",
        "bool",
        False,
        "scale every feature column to unit variance before embedding (default: raw, as the paper)",
        flag="--standardize",
    ),
    Option("progress_every", "int", 50, "iterations between progress reports", low=1),
    # Long takes (docs/method.md, "Long takes"): run t-SNE on every ``stride``-th frame (and the
    # last) and place the others by interpolation in time (keyposes.embedding.subsample); 1 is the
    # full run. ``max_frames`` instead chooses the smallest stride that embeds at most that many
    # frames (subsample.stride_for); None: no limit.
    Option(
        "stride",
        "int",
        1,
        "long takes: run t-SNE on every K-th frame (and the last) and place the others "
        "by interpolation in time, about K times faster; keys measured against the full run in "
        "docs/method.md, 'Long takes' (1: the full run)",
        low=1,
        strict=True,
        what="t-SNE on every k-th frame",
        rule="a whole number of at least 1",
        flag="--tsne-stride",
        metavar="K",
    ),
    Option(
        "max_frames",
        "int",
        None,
        "long takes: the smallest --tsne-stride that gives t-SNE at most N frames (none: no limit)",
        low=MIN_FRAMES,
        none=True,
        strict=True,
        what="the most frames t-SNE embeds",
        rule=f"a whole number of at least {MIN_FRAMES}",
        flag="--tsne-max-frames",
        metavar="N",
    ),
    Option(
        "initialization",
        "any",
        "pca",
        "the start: 'pca' (default), 'random', or an array of shape (n_frames, n_components)",
    ),
)
#: The settings recorded beside results: every option but ``initialization`` (an array is not
#: recorded; :func:`record` says which start was used).
TSNE_DEFAULTS: dict[str, Any] = {o.name: o.default for o in OPTIONS if o.name != "initialization"}

#: From this many frames the default t-SNE uses every core; below it, one thread. The
#: per-iteration work of a short clip is too small to share out, and on a busy 2-core machine
#: a second thread then only waits: 343 frames took 24.7 s on 2 threads against 1.3 s on one
#: there, while a 4906-frame clip took 22 s against 31 s on a free machine (docs/method.md).
TSNE_THREADS_MIN_FRAMES = 2000


def tsne_threads(n_jobs: int | None, n_frames: int) -> int:
    """The threads t-SNE runs on: ``n_jobs`` as given, or for ``None`` every core from
    :data:`TSNE_THREADS_MIN_FRAMES` frames and one thread below."""
    if n_jobs is not None:
        return int(n_jobs)
    return -1 if n_frames >= TSNE_THREADS_MIN_FRAMES else 1


def check(s: dict[str, Any]) -> None:
    """The rules that tie t-SNE options together (each option's own range is in :data:`OPTIONS`)."""
    early, total = int(float(s["early_exaggeration_iter"])), int(float(s["max_iter"]))
    if total < early:
        raise SettingsError(
            f"max_iter (total iterations, {total}) must be at least early_exaggeration_iter "
            f"({early}): the early-exaggeration iterations count towards the total"
        )
    if s["max_frames"] is not None and s["stride"] != 1:
        raise SettingsError("give stride or max_frames (which chooses the stride), not both")


def run(
    X: np.ndarray,
    n_components: int,
    random_state,
    progress: Progress | None,
    *,
    perplexity,
    initial_dims,
    early_exaggeration,
    early_exaggeration_iter,
    initial_momentum,
    final_momentum,
    momentum_switch_iter,
    max_iter,
    learning_rate,
    min_gain,
    theta,
    neighbors,
    n_jobs,
    progress_every,
    initialization="pca",
) -> np.ndarray:
    from openTSNE import TSNEEmbedding, affinity
    from openTSNE import initialization as init_schemes

    n_frames = X.shape[0]  # at least MIN_FRAMES and n_components + 1 (see embed)
    n_jobs = tsne_threads(n_jobs, n_frames)
    max_iter = int(max_iter)
    early_exaggeration_iter = int(early_exaggeration_iter)
    # openTSNE needs at least 3 * perplexity neighbours; the reference code would instead
    # fail to reach the perplexity. Short clips (a few seconds) get the largest usable one.
    perplexity = float(min(float(perplexity), (n_frames - 1) / 3.0))
    if initial_dims is not None:
        initial_dims = int(initial_dims)
        if initial_dims < n_components:
            raise SettingsError(
                f"initial_dims (the PCA pre-reduction, {initial_dims}) must be at least n_components ({n_components})"
            )
        # n_frames centred frames span at most n_frames - 1 dimensions: a short clip is
        # reduced to those (nothing is lost), as its perplexity is lowered.
        initial_dims = min(initial_dims, n_frames - 1)
    if initial_dims is not None and X.shape[1] > initial_dims:
        from sklearn.decomposition import PCA

        # The reference code's PCA pre-reduction (its default: 30 dimensions).
        X = PCA(n_components=initial_dims, random_state=random_state).fit_transform(X)

    aff = affinity.PerplexityBasedNN(
        X,
        perplexity=perplexity,
        method=neighbors,
        n_jobs=n_jobs,
        random_state=random_state,
        verbose=False,
    )
    if isinstance(initialization, str):
        if initialization == "pca":
            Y0 = init_schemes.pca(X, n_components=n_components, random_state=random_state)
        elif initialization == "random":
            Y0 = init_schemes.random(n_frames, n_components=n_components, random_state=random_state)
        else:
            raise SettingsError(f"unknown initialization {initialization!r}; use 'pca', 'random' or an array")
    else:
        Y0 = np.array(initialization, dtype=np.float64)
        if Y0.shape != (n_frames, n_components):
            raise SettingsError(f"initialization must have shape {(n_frames, n_components)}, got {Y0.shape}")

    embedding = TSNEEmbedding(
        Y0,
        aff,
        negative_gradient_method="bh",  # openTSNE's FFT method is 2-D only
        theta=theta,
        learning_rate=learning_rate,
        n_jobs=n_jobs,
        random_state=random_state,
        verbose=False,
    )

    # The reference schedule changes exaggeration and momentum at different iterations
    # (100 and 250); openTSNE ties both to one switch, so run the phases one by one. The
    # optimiser's gains and update carry over between calls on the same embedding.
    switches = sorted({0, early_exaggeration_iter, min(int(momentum_switch_iter), max_iter), max_iter})
    every = int(progress_every)
    for begin, end in pairwise(switches):
        if end <= begin:
            continue
        callbacks = None
        if progress is not None:
            callbacks = [_ProgressCallback(progress, begin, max_iter, every)]
        embedding.optimize(
            n_iter=end - begin,
            exaggeration=early_exaggeration if begin < early_exaggeration_iter else None,
            momentum=initial_momentum if begin < momentum_switch_iter else final_momentum,
            min_gain=min_gain,
            callbacks=callbacks,
            # the first phase also reports after _FIRST_REPORT iterations, so that a rate
            # (and with it an ETA) is known early on a long take; callbacks only add the
            # KL evaluation to those iterations, never change the gradient
            callbacks_every_iters=math.gcd(every, _FIRST_REPORT) if begin == 0 else every,
            inplace=True,
            propagate_exception=True,
        )
    if progress is not None:
        progress(max_iter, max_iter)
    return np.array(embedding)


#: The first t-SNE progress report comes after this many iterations (then every
#: ``progress_every``), so that a measured rate is available early.
_FIRST_REPORT = 10


class _ProgressCallback:
    """openTSNE callback that reports the iteration counted over all phases.

    ``progress(0, total)`` when the first phase is about to start (affinities and
    initialisation done), then ``progress(i, total)`` at every multiple of ``every`` and at
    iteration :data:`_FIRST_REPORT`.
    """

    def __init__(self, progress: Progress, offset: int, total: int, every: int = 50):
        self.progress, self.offset, self.total, self.every = progress, offset, total, every

    def optimization_about_to_start(self):
        if self.offset == 0:
            self.progress(0, self.total)

    def __call__(self, iteration, error, embedding):
        done = self.offset + iteration
        if done % self.every == 0 or done == _FIRST_REPORT:
            self.progress(done, self.total)
        return False  # never stop the optimisation


def record(settings: dict[str, Any]) -> dict[str, Any]:
    """The settings JSON-ready: an ``initialization`` array is recorded as ``"array"``."""
    init = settings.get("initialization", "pca")
    return {**settings, "initialization": init if isinstance(init, str) else "array"}


TSNE = Embedding(
    run,
    OPTIONS,
    "t-SNE",
    check=check,
    extra_options=("initialization",),
    record=record,
    reports_progress=True,
    threads_option="n_jobs",
    subsamples=True,
    min_frames=MIN_FRAMES,
    libraries=("scipy.linalg", "sklearn.decomposition", "sklearn.manifold", "openTSNE"),
    summary="defaults: the reference MATLAB schedule the paper ran, see docs/method.md",
)
