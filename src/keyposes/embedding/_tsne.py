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

from keyposes.embedding._protocol import Embedding, Progress, integer, number
from keyposes.errors import SettingsError

__all__ = ["MIN_FRAMES", "TSNE", "TSNE_DEFAULTS", "TSNE_THREADS_MIN_FRAMES", "check", "run", "tsne_threads"]

#: The paper-faithful t-SNE settings (openTSNE units), the defaults of ``embed(X, "tsne")``.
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
TSNE_DEFAULTS: dict[str, Any] = {
    "perplexity": 30.0,
    "initial_dims": 30,
    "early_exaggeration": 4.0,
    "early_exaggeration_iter": 100,
    "initial_momentum": 0.5,
    "final_momentum": 0.8,
    "momentum_switch_iter": 250,
    "max_iter": 1000,
    "learning_rate": 2000.0,
    "min_gain": 0.01,
    "theta": 0.5,
    "neighbors": "exact",
    # None: every core from TSNE_THREADS_MIN_FRAMES frames, one thread below (see _tsne_threads).
    # The number of threads changes nothing in the result: measured, the same embedding to the
    # bit with 1 and 2 threads (tests/embedding/test_tsne_threads.py; the sample walk and 13_29, docs/method.md)
    "n_jobs": None,
    "standardize": False,
    "progress_every": 50,
    # Long takes (docs/method.md, "Long takes"): run t-SNE on every ``stride``-th frame (and the
    # last) and place the others by interpolation in time (keyposes.embedding.subsample); 1 is the
    # full run. ``max_frames`` instead chooses the smallest stride that embeds at most that many
    # frames (subsample.stride_for); None: no limit.
    "stride": 1,
    "max_frames": None,
}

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


# t-SNE below this many frames is not meaningful: the perplexity is lowered to
# (n_frames - 1) / 3 on short clips, which at 4 frames is 1 (each frame's affinities all on
# its single nearest neighbour); 5 frames give perplexity 4/3.
MIN_FRAMES = 5


def check(s: dict[str, Any]) -> None:
    """Refuse t-SNE settings that cannot work, naming the option and the rule."""
    perplexity = number(s, "perplexity")
    if not perplexity > 0 or not np.isfinite(perplexity):
        raise SettingsError(f"perplexity must be positive, got {s['perplexity']!r}")
    if s["initial_dims"] is not None and not integer(s, "initial_dims") >= 1:
        raise SettingsError(
            f"initial_dims (the PCA pre-reduction) must be at least 1, or None for none; "
            f"got {s['initial_dims']!r}"
        )
    exaggeration = number(s, "early_exaggeration")
    if not exaggeration > 0 or not np.isfinite(exaggeration):
        raise SettingsError(f"early_exaggeration must be positive, got {s['early_exaggeration']!r}")
    early, total = integer(s, "early_exaggeration_iter"), integer(s, "max_iter")
    if early < 0:
        raise SettingsError(
            f"early_exaggeration_iter (iterations of early exaggeration) must be 0 or more, got {early}"
        )
    if total < 0:
        raise SettingsError(f"max_iter (total iterations) must be 0 or more, got {total}")
    if total < early:
        raise SettingsError(
            f"max_iter (total iterations, {total}) must be at least early_exaggeration_iter "
            f"({early}): the early-exaggeration iterations count towards the total"
        )
    if integer(s, "momentum_switch_iter") < 0:
        raise SettingsError(f"momentum_switch_iter must be 0 or more, got {s['momentum_switch_iter']!r}")
    for name in ("initial_momentum", "final_momentum"):
        if not 0 <= number(s, name) < 1:
            raise SettingsError(f"{name} must be in [0, 1), got {s[name]!r}")
    if s["learning_rate"] != "auto":
        if isinstance(s["learning_rate"], str):
            raise SettingsError(f"learning_rate must be a positive number or 'auto', got {s['learning_rate']!r}")
        rate = number(s, "learning_rate")
        if not rate > 0 or not np.isfinite(rate):
            raise SettingsError(f"learning_rate must be a positive number or 'auto', got {s['learning_rate']!r}")
    if not 0 <= number(s, "min_gain") < 1:
        raise SettingsError(f"min_gain must be in [0, 1), got {s['min_gain']!r}")
    theta = number(s, "theta")
    if not theta >= 0 or not np.isfinite(theta):
        raise SettingsError(f"theta (Barnes-Hut accuracy) must be 0 or more, got {s['theta']!r}")
    if s["n_jobs"] is not None and integer(s, "n_jobs") == 0:
        raise SettingsError("n_jobs must not be 0: give the number of threads, -1 for all cores, or None")
    if integer(s, "progress_every") < 1:
        raise SettingsError(f"progress_every must be at least 1, got {s['progress_every']!r}")
    if isinstance(s["stride"], bool) or integer(s, "stride") < 1:
        raise SettingsError(f"stride (t-SNE on every k-th frame) must be a whole number of at least 1, "
                            f"got {s['stride']!r}")
    if s["max_frames"] is not None:
        if isinstance(s["max_frames"], bool) or integer(s, "max_frames") < MIN_FRAMES:
            raise SettingsError(f"max_frames (the most frames t-SNE embeds) must be a whole number of at least "
                                f"{MIN_FRAMES}, got {s['max_frames']!r}")
        if integer(s, "stride") != 1:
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
                f"initial_dims (the PCA pre-reduction, {initial_dims}) must be at least "
                f"n_components ({n_components})"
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


TSNE = Embedding(run, TSNE_DEFAULTS, "t-SNE", check=check, extra_options=("initialization",), record=record,
                 reports_progress=True, threads_option="n_jobs", subsamples=True, min_frames=MIN_FRAMES,
                 libraries=("scipy.linalg", "sklearn.decomposition", "sklearn.manifold", "openTSNE"))
