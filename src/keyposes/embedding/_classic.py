"""PCA and Isomap: their defaults, their checks and their runs.

PCA is numpy's SVD (deterministic, no scikit-learn import); Isomap is scikit-learn's, fitted on
at most ``max_fit_frames`` frames and the rest placed by ``Isomap.transform``.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from typing import Any

import numpy as np

from keyposes.embedding._protocol import Embedding, Progress, integer
from keyposes.errors import SettingsError
from keyposes.options import Option

__all__ = ["ISOMAP", "ISOMAP_DEFAULTS", "ISOMAP_OPTIONS", "PCA", "PCA_DEFAULTS", "PCA_OPTIONS", "check_isomap"]

#: The options of ``embed(X, "pca")``.
PCA_OPTIONS = (
    Option(
        "standardize",
        "bool",
        False,
        "scale every feature column to unit variance before embedding (default: raw, as the paper)",
    ),
)
PCA_DEFAULTS: dict[str, Any] = {o.name: o.default for o in PCA_OPTIONS}

#: The options of ``embed(X, "isomap")``. ``max_fit_frames``: Isomap's geodesic distances
#: come from one Dijkstra search per fitted frame, O(n^2 log n) time and several dense
#: (n x n) float64 matrices (200 MB each at 5000 frames): 4.4 s for the 4592 frames of
#: CMU 13_29. Longer clips than ``max_fit_frames`` are fitted on every k-th frame (at most
#: ``max_fit_frames``; at 120 fps a stride of 2 or 3 still samples the motion at 40-60 Hz)
#: and the remaining frames are placed with ``Isomap.transform`` (geodesics through their
#: fitted neighbours), which keeps a long clip's Isomap run near a second.
ISOMAP_OPTIONS = (
    Option("n_neighbors", "int", 10, "neighbours of each frame in the graph", low=1),
    Option(
        "max_fit_frames",
        "int",
        2000,
        "longer clips are fitted on every k-th frame (at most this many) and "
        "the rest placed by Isomap.transform; at least n_neighbors + 2",
        unit="frames",
        none=True,
    ),
    Option(
        "standardize",
        "bool",
        False,
        "scale every feature column to unit variance before embedding (default: raw, as the paper)",
    ),
    Option(
        "n_jobs",
        "int",
        None,
        "processes of the neighbour search, -1 for every core",
        none=True,
        refuse=(0,),
        rule="not be 0: give the number of processes, -1 for all cores, or None",
    ),
)
ISOMAP_DEFAULTS: dict[str, Any] = {o.name: o.default for o in ISOMAP_OPTIONS}


def check_isomap(s: dict[str, Any]) -> None:
    """The rule that ties Isomap's options together (each one's own range is in the table)."""
    n_neighbors = int(float(s["n_neighbors"]))
    if s["max_fit_frames"] is None or integer(s, "max_fit_frames") < n_neighbors + 2:
        raise SettingsError(
            f"max_fit_frames must be a whole number of at least n_neighbors + 2 "
            f"({n_neighbors + 2}), got {s['max_fit_frames']!r}"
        )


def _pca(
    X: np.ndarray, n_components: int, random_state: int | None = None, progress: Progress | None = None
) -> np.ndarray:
    # numpy's SVD rather than scikit-learn's PCA: the same numbers (checked to 1e-12 on
    # CMU 13_29), without the 2 s it takes to import scikit-learn, which is more than the
    # PCA itself. Signs follow scikit-learn's convention (the largest loading of each
    # component positive), so the result is deterministic.
    n_components = min(n_components, *X.shape)
    Xc = X - X.mean(axis=0)
    U, S, Vt = np.linalg.svd(Xc, full_matrices=False)
    signs = np.sign(Vt[np.arange(Vt.shape[0]), np.argmax(np.abs(Vt), axis=1)])
    signs[signs == 0] = 1.0
    return (U[:, :n_components] * S[:n_components]) * signs[:n_components]


@contextmanager
def _seeded_global_rng(seed: int):
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _isomap(
    X: np.ndarray,
    n_components: int,
    random_state: int | None = None,
    progress: Progress | None = None,
    *,
    n_neighbors,
    max_fit_frames,
    n_jobs,
) -> np.ndarray:
    from scipy.sparse import SparseEfficiencyWarning
    from sklearn.manifold import Isomap

    n_frames = X.shape[0]
    stride = int(np.ceil(n_frames / int(max_fit_frames)))
    fit_rows = np.arange(0, n_frames, stride)
    # Like the t-SNE perplexity, the neighbourhood shrinks on short clips: a frame has at
    # most (fitted frames - 1) neighbours.
    n_neighbors = min(int(n_neighbors), fit_rows.size - 1)
    # ARPACK (3 eigenvectors of the kernel, 0.4 s at 4592 frames, against 10 s for the dense
    # solver). scikit-learn's Isomap does not pass a seed to its KernelPCA, whose ARPACK start
    # vector then comes from NumPy's global generator: seed that for the fit and restore it,
    # so the result is the same on every run and the caller's global state is untouched.
    model = Isomap(
        n_neighbors=n_neighbors,
        n_components=n_components,
        eigen_solver="arpack",
        path_method="D",
        n_jobs=n_jobs,
    )
    with _seeded_global_rng(0), warnings.catch_warnings():
        # A motion clip's neighbour graph can split where the performer pauses or jumps;
        # scikit-learn then joins the pieces itself and warns that this "might be slow",
        # which is harmless at our sizes.
        warnings.filterwarnings("ignore", message="The number of connected components", category=UserWarning)
        # ... and while joining them it edits a CSR matrix in place, which SciPy flags as
        # slow; the edit is a handful of entries.
        warnings.filterwarnings("ignore", message="Changing the sparsity structure", category=SparseEfficiencyWarning)
        Y_fit = model.fit_transform(X[fit_rows])
        if stride == 1:
            return Y_fit
        Y = np.empty((n_frames, Y_fit.shape[1]))
        Y[fit_rows] = Y_fit
        rest = np.setdiff1d(np.arange(n_frames), fit_rows)
        # transform() builds (n_query, n_fit) geodesic distances: chunk the queries to
        # keep that below about the size of the fit's own matrices.
        chunk = max(1, int(max_fit_frames) // 2)
        for start in range(0, rest.size, chunk):
            rows = rest[start : start + chunk]
            Y[rows] = model.transform(X[rows])
    return Y


PCA = Embedding(_pca, PCA_OPTIONS, "PCA", libraries=("scipy.linalg",))
ISOMAP = Embedding(
    _isomap,
    ISOMAP_OPTIONS,
    "Isomap",
    check=check_isomap,
    frames_note=" (its own bound: max_fit_frames)",
    libraries=("scipy.linalg", "sklearn.decomposition", "sklearn.manifold"),
)
