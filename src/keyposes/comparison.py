"""Several methods on one clip at the same number of keys: the paper's Table 2.

:func:`compare` runs :func:`keyposes.pipeline.extract` once per method (and embedding),
sharing the clip's arrays and its embeddings, and optionally samples each method's
error-versus-keys curve.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from keyposes import metrics
from keyposes.embedding import embedding
from keyposes.errors import SettingsError
from keyposes.features import make_clip
from keyposes.motion import Motion
from keyposes.pipeline import Embeddings, Progress, check_fits, clip_range, extract, naming
from keyposes.reconstruction import interpolate
from keyposes.result import COMPARE_COLUMNS, Extraction
from keyposes.selection import SELECTORS, Budget, inputs_for, method_key, select
from keyposes.settings import Settings

__all__ = ["DEFAULT_METHODS", "Comparison", "compare", "error_curve_counts", "method_names"]

#: Every registered method, in the registry's order.
DEFAULT_METHODS = tuple(SELECTORS)


@dataclass(frozen=True, eq=False)
class Comparison:
    """Several methods on one clip (the paper's Table 2).

    Attributes
    ----------
    source : str or None
    n_frames : int
        Frames in the file.
    frames_used : (int, int)
        First and last file frame used.
    n_keys : int or None
        The count every method got; ``None`` under an error budget (each has its own).
    results : dict of str to Extraction
        By result name (:func:`keyposes.selection.method_key`), in the order compared.
    error_curves : dict of str to (ndarray, ndarray)
        Result name -> (counts, MAE of the linear rebuild at each count).
    skipped : dict of str to str
        Methods left out, and why.
    """

    source: str | None
    n_frames: int
    frames_used: tuple[int, int]
    n_keys: int | None
    results: dict[str, Extraction]
    error_curves: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The ``keyposes compare --json`` record of this clip."""
        record: dict[str, Any] = {
            "source": self.source,
            "n_frames": self.n_frames,
            "frames_used": list(self.frames_used),
            "n_keys": self.n_keys,
            "results": {name: _entry(ex) for name, ex in self.results.items()},
        }
        if self.skipped:
            record["skipped"] = dict(self.skipped)
        if self.error_curves:
            record["error_curves"] = {
                k: {"n_keys": c.tolist(), "mae": e.tolist()} for k, (c, e) in self.error_curves.items()
            }
        return record


def _entry(ex: Extraction) -> dict[str, Any]:
    row = ex.result.row()
    return {k: row[k] for k in COMPARE_COLUMNS}


def method_names(methods: Sequence[str], embeddings: Sequence[str]) -> list[str]:
    """Result names: a method that embeds gets one name per embedding (``"curves:pca"``).

    Examples
    --------
    >>> method_names(["curves", "optimal"], ["tsne", "pca"])
    ['curves:tsne', 'curves:pca', 'optimal']
    """
    names: list[str] = []
    for m in methods:
        if "embedding" in SELECTORS[m].needs:
            names.extend(method_key(m, e) for e in embeddings)
        else:
            names.append(m)
    return names


def error_curve_counts(n_frames: int, *, max_rate: float = 0.10, n_points: int = 12) -> NDArray[np.int64]:
    """Counts at which error-versus-keys curves are sampled: 2 .. 10 % of the frames."""
    top = max(3, int(round(max_rate * n_frames)))
    return np.unique(np.linspace(2, min(top, n_frames), n_points).round().astype(np.int64))


def compare(
    motion: Motion,
    settings: Settings | None = None,
    *,
    methods: Sequence[str] = DEFAULT_METHODS,
    embeddings: Sequence[str] = ("tsne",),
    keys_from: str | None = None,
    selector_options: Mapping[str, Mapping[str, Any]] | None = None,
    error_curves: bool = False,
    progress: Progress | None = None,
) -> Comparison:
    """Every method on one clip at the same number of keys, as the paper's Table 2.

    Parameters
    ----------
    motion : Motion
    settings : Settings, optional
        Everything but the method, the embedding and the selector options, which come from
        ``methods``, ``embeddings`` and ``selector_options``.
    methods : sequence of str
        Keys of :data:`keyposes.selection.SELECTORS`.
    embeddings : sequence of str
        The embeddings of the methods that embed (each gives one result).
    keys_from : str, optional
        With no count, rate or error limit in ``settings.budget``: the result whose own count
        every method gets (default: the first method, when it chooses its own count).
    selector_options : mapping of str to mapping, optional
        Method -> its options.
    error_curves : bool
        Also sample each method's MAE (linear rebuild) on counts up to 10 % of the frames.
    progress : callable, optional
        Progress of long t-SNE runs.

    Returns
    -------
    Comparison

    Notes
    -----
    ``optimal`` minimises the total squared channel error of the linear rebuild, so its
    ``mae`` is not always the smallest, but its squared error is.

    Examples
    --------
    >>> import keyposes as kp
    >>> c = kp.compare(kp.read(kp.sample_path()), kp.Settings(budget=kp.Budget(n_keys=12)),
    ...                methods=["uniform", "optimal"])
    >>> list(c.results), c.n_keys
    (['uniform', 'optimal'], 12)
    >>> c.results["optimal"].result.errors.rmse <= c.results["uniform"].result.errors.rmse
    True
    """
    settings = Settings() if settings is None else settings
    sel_opts = dict(selector_options or {})
    embeddings = list(embeddings)
    with naming(motion.source):
        for e in embeddings:
            embedding(e)  # a SettingsError listing the choices
        for m in methods:
            if m not in SELECTORS:
                raise SettingsError(f"unknown method {m!r}; choose one of {', '.join(SELECTORS)}")
        if not embeddings and any("embedding" in SELECTORS[m].needs for m in methods):
            raise SettingsError("a method that embeds the frames needs at least one embedding")
        clip = make_clip(motion, keep_reference_frame=settings.keep_reference_frame, **clip_range(motion, settings))
        check_fits(clip, settings, motion)
        skipped = {}
        if clip.quaternions is None:
            # marker data has no joint rotations to measure a quaternion distance on
            for m in methods:
                if "quaternions" in SELECTORS[m].needs:
                    skipped[m] = "it needs joint rotations, and marker data has none"
            methods = [m for m in methods if m not in skipped]
        if not clip.positions_known:
            # no bone lengths (AMASS without a body model): the joint positions are the root's path
            for m in methods:
                needs = SELECTORS[m].needs
                if "positions" in needs and "quaternions" not in needs:
                    skipped[m] = "it needs joint positions, and the clip has no bone lengths (--body-model)"
            methods = [m for m in methods if m not in skipped]
        names = method_names(methods, embeddings)
        if not names:
            raise SettingsError("no method left to compare")
    cache = Embeddings(clip, progress)

    def settings_of(name: str, budget: Budget) -> Settings:
        method, _, emb = name.partition(":")
        with naming(motion.source):
            return settings.replace(
                method=method,
                embedding=emb or (embeddings[0] if embeddings else "tsne"),
                selector_options=sel_opts.get(method, {}),
                budget=budget,
            )

    def run(name: str, budget: Budget) -> Extraction:
        return extract(motion, settings_of(name, budget), clip=clip, embeddings=cache)

    budget = settings.budget
    count = budget.count(clip.n_frames)
    results: dict[str, Extraction] = {}
    if count is None and budget.max_error is None:
        leader = keys_from
        if leader is None and SELECTORS[methods[0]].own_count:
            leader = names[0]
        if leader is None:
            raise SettingsError(
                "give a number of keys, a key rate or an error budget (or a method that chooses its own count)"
            )
        if leader in SELECTORS:
            leader = method_key(leader, embeddings[0] if embeddings else None)
        results[leader] = run(leader, budget)
        count = results[leader].result.n_keys
        budget = Budget(n_keys=count, measure=budget.measure)
    for name in names:
        if name not in results:
            results[name] = run(name, budget)
    results = {name: results[name] for name in names if name in results} | {
        k: v for k, v in results.items() if k not in names
    }
    curves = _error_curves(clip, cache, results) if error_curves else {}
    return Comparison(
        source=motion.source,
        n_frames=motion.n_frames,
        frames_used=(clip.start, clip.start + clip.n_frames - 1),
        n_keys=None if count is None else int(count),
        results=results,
        error_curves=curves,
        skipped=skipped,
    )


def _error_curves(clip, cache: Embeddings, results: Mapping[str, Extraction]) -> dict:
    counts = error_curve_counts(clip.n_frames)

    def mae(keys) -> float:
        return metrics.channel_errors(clip.channels, interpolate(clip.channels, keys), clip.rotation_columns)["mae"]

    out = {}
    for name, ex in results.items():
        s = ex.result.settings
        entry = SELECTORS[s.method]
        Y = cache.get(s)[0] if s.embeds else None
        x = inputs_for(clip, s.method, features=s.features, embedding=Y)
        opts = dict(s.selector_options)
        if entry.by_count is not None:
            by_count = entry.by_count(x, int(counts[-1]), **opts)  # every count in one pass
        else:

            def by_count(n, x=x, method=s.method, opts=opts):
                return select(x, method, Budget(n_keys=int(n)), **opts)

        out[name] = (counts, np.array([mae(by_count(int(n))) for n in counts]))
    return out
