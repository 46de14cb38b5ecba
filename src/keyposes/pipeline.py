"""The whole job for one clip: the CLI, batch runs and the report all go through here.

:func:`extract` runs one selection method on one clip and measures what the keys keep;
:func:`compare` runs several methods at the same number of keys (the paper's Table 2).
Both return records whose ``record`` attribute is the JSON-ready dictionary the CLI writes.
"""

from __future__ import annotations

import inspect
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from keyposes import metrics
from keyposes.clip import FEATURES, Clip
from keyposes.motion import Motion

__all__ = [
    "BUDGET_MEASURES",
    "DEFAULT_METHODS",
    "Comparison",
    "Extraction",
    "compare",
    "evaluate",
    "extract",
    "resolve_count",
]

DEFAULT_METHODS = ("curves", "uniform", "saliency", "quaternion", "greedy", "optimal")
BUDGET_MEASURES = ("position_max_cm", "position_p99_cm", "position_mean_cm", "max_abs", "mae")
REBUILDS = ("slerp", "linear")


@dataclass(frozen=True, eq=False)
class Evaluation:
    """What a set of keys keeps of a clip.

    Attributes
    ----------
    rebuilt_channels : ndarray of shape (n_frames, n_channels)
        The channels rebuilt by linear interpolation (the paper's reconstruction).
    rebuilt_positions : ndarray of shape (n_frames, n_joints, 3)
        Joint positions of the rebuilt clip (``rebuild`` mode), centimetres.
    channel_error : ndarray of shape (n_frames,)
        Mean absolute channel error of each frame.
    position_error : ndarray of shape (n_frames,)
        Mean joint position error of each frame, centimetres.
    errors : dict
        :func:`keyposes.metrics.channel_errors` and :func:`~keyposes.metrics.position_errors`
        merged; frames are row indices of the clip.
    """

    rebuilt_channels: np.ndarray
    rebuilt_positions: np.ndarray
    channel_error: np.ndarray
    position_error: np.ndarray
    errors: dict


@dataclass(frozen=True, eq=False)
class Extraction:
    """One method's keys on one clip, with the arrays the figures and the report draw.

    Frame indices in the arrays (``keys`` included) run over the frames used, 0 to
    ``n_frames - 1``; ``record`` gives them as indices into the file.
    """

    source: str | None
    fps: float
    start: int
    joint_names: tuple[str, ...]
    parents: np.ndarray | None
    method: str
    embedding_name: str | None
    Y: np.ndarray | None
    curves: np.ndarray | None
    keys: np.ndarray
    positions: np.ndarray
    rebuilt_positions: np.ndarray
    channel_error: np.ndarray
    position_error: np.ndarray
    record: dict


@dataclass(frozen=True, eq=False)
class Comparison:
    """Several methods on one clip at the same number of keys (the paper's Table 2)."""

    source: str | None
    n_frames: int
    n_keys: int | None  # None under an error budget: each method has its own count
    results: dict[str, Extraction]
    error_curves: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    record: dict = field(default_factory=dict)


def resolve_count(n_frames: int, *, n_keys: int | None = None, key_rate: float | None = None) -> int | None:
    """The number of keys asked for, or ``None`` when neither a count nor a rate is given.

    ``key_rate`` is a fraction of the frames used (0.04 = 4 %), turned into a count by
    :func:`keyposes.selection.n_keys_for_rate` (halves round up, never below 2). Raises
    ``ValueError`` for a count outside 2 .. n_frames.
    """
    from keyposes.selection import check_n_keys, n_keys_for_rate

    if n_keys is not None and key_rate is not None:
        raise ValueError("give a number of keys or a key rate, not both")
    if key_rate is not None:
        return n_keys_for_rate(key_rate, n_frames)
    if n_keys is None:
        return None
    return check_n_keys(n_keys, n_frames)


def evaluate(clip: Clip, keys: np.ndarray, *, rebuild: str = "slerp") -> Evaluation:
    """Rebuild ``clip`` from ``keys`` and measure the errors.

    Channels are rebuilt by linear interpolation, as the paper does, and compared as the
    paper's formula says (rotations as angles). Joint positions are rebuilt by ``rebuild``:
    ``"slerp"`` (joint rotations slerped, positions lerped: what an animation system plays)
    or ``"linear"`` (forward kinematics of the linearly rebuilt channels).
    """
    from keyposes.reconstruction import interpolate, rebuilt_positions

    if rebuild not in REBUILDS:
        raise ValueError(f"unknown rebuild {rebuild!r}; choose one of {', '.join(REBUILDS)}")
    keys = np.asarray(keys, dtype=np.int64)
    X_r = interpolate(clip.channels, keys)
    P_r = rebuilt_positions(clip, keys, mode=rebuild)
    errors = metrics.channel_errors(clip.channels, X_r, clip.rotation_columns)
    errors.update(metrics.position_errors(clip.positions, P_r, clip.joint_names))
    return Evaluation(
        rebuilt_channels=X_r,
        rebuilt_positions=P_r,
        channel_error=metrics.frame_channel_error(clip.channels, X_r, clip.rotation_columns),
        position_error=metrics.position_distances(clip.positions, P_r).mean(axis=1),
        errors=errors,
    )


def _budget_error(clip: Clip, measure: str, rebuild: str) -> Callable[[np.ndarray], float]:
    if measure not in BUDGET_MEASURES:
        raise ValueError(f"unknown error measure {measure!r}; choose one of {', '.join(BUDGET_MEASURES)}")
    if measure.startswith("position"):
        from keyposes.reconstruction import rebuilt_positions

        def error(keys):
            return metrics.position_errors(clip.positions, rebuilt_positions(clip, keys, mode=rebuild))[measure]

    else:
        from keyposes.reconstruction import interpolate

        def error(keys):
            return metrics.channel_errors(clip.channels, interpolate(clip.channels, keys), clip.rotation_columns)[measure]

    return error


@dataclass
class _Embeddings:
    """Embeddings computed once per (features, method) for one clip."""

    clip: Clip
    random_state: int
    options: Mapping
    progress: Callable | None
    cache: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def get(self, features: str, method: str) -> np.ndarray:
        from keyposes.embedding import embed

        key = (features, method)
        if key not in self.cache:
            t0 = time.perf_counter()
            kw = dict(self.options)
            if method == "tsne" and self.progress is not None:
                kw["progress"] = self.progress
            self.cache[key] = embed(
                self.clip.feature_matrix(features), method, random_state=self.random_state, **kw
            )
            self.seconds[key] = time.perf_counter() - t0
        return self.cache[key]


def _selector(
    clip: Clip,
    method: str,
    embeddings: _Embeddings,
    *,
    embedding: str,
    features: str,
    options: Mapping,
) -> Callable[[int | None], np.ndarray]:
    """``select(n_keys) -> keys`` for one method on one clip (embedding computed once)."""
    if method == "curves":
        from keyposes.selection.curves import select_from_embedding

        Y = embeddings.get(features, embedding)
        return lambda n: select_from_embedding(Y, n_keys=n, fps=clip.fps, **options)
    from keyposes.selection import SELECTORS

    if method not in SELECTORS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(SELECTORS)}")
    fn = SELECTORS[method]
    accepted = inspect.signature(fn).parameters
    unknown = sorted(k for k in options if k not in accepted or k in ("clip", "n_keys"))
    if unknown:
        raise ValueError(f"method {method!r} takes no option {', '.join(unknown)}")
    options = dict(options)
    if "features" in accepted:  # greedy and optimal rebuild the feature matrix asked for
        options.setdefault("features", features)
    elif features != "channels":
        raise ValueError(f"method {method!r} does not use --features (it works on its own inputs)")

    def select(n):
        if n is None:
            raise ValueError(f"method {method!r} needs a number of keys, a key rate or an error budget")
        return fn(clip, n_keys=n, **options)

    return select


def _file_errors(errors: dict, start: int) -> dict:
    out = dict(errors)
    for k in ("max_abs_frame", "position_max_frame"):
        out[k] = int(out[k]) + start
    return out


def _extraction(
    motion: Motion,
    clip: Clip,
    method: str,
    keys: np.ndarray,
    ev: Evaluation,
    *,
    embedding: str | None,
    features: str,
    Y: np.ndarray | None,
    params: dict,
    random_state: int,
    seconds: float,
) -> Extraction:
    curves_y = None
    if Y is not None:
        from keyposes.selection.curves import DEFAULT_SMOOTHING, characteristic_curves

        smoothing = params["selector"].get("smoothing", DEFAULT_SMOOTHING)
        curves_y = characteristic_curves(Y, fps=clip.fps, smoothing=smoothing)
    errors = _file_errors(ev.errors, clip.start)
    if isinstance(errors.get("max_abs_channel"), (int, np.integer)):
        errors["max_abs_channel"] = motion.channel_names[errors["max_abs_channel"]]
    record = {
        "source": motion.source,
        "format": motion.format,
        "n_frames": motion.n_frames,
        "frames_used": [clip.start, clip.start + clip.n_frames - 1],
        "reference_frame": motion.reference_frame,
        "fps": motion.fps,
        "method": method,
        "embedding": embedding,
        "features": features,
        "params": params,
        "random_state": random_state,
        "keys": [int(k) + clip.start for k in keys],
        "n_keys": int(len(keys)),
        "compression_ratio": float(len(keys) / clip.n_frames),
        "errors": errors,
        "length_unit": motion.length_unit,
        "cm_per_unit": motion.cm_per_unit,
        "seconds": round(float(seconds), 4),
    }
    skel = motion.skeleton
    return Extraction(
        source=motion.source,
        fps=clip.fps,
        start=clip.start,
        joint_names=clip.joint_names,
        parents=None if skel is None else skel.parents,
        method=method,
        embedding_name=embedding,
        Y=Y,
        curves=curves_y,
        keys=np.asarray(keys, dtype=np.int64),
        positions=clip.positions,
        rebuilt_positions=ev.rebuilt_positions,
        channel_error=ev.channel_error,
        position_error=ev.position_error,
        record=record,
    )


def _check_choice(value: str, choices: Sequence[str], what: str) -> None:
    if value not in choices:
        raise ValueError(f"unknown {what} {value!r}; choose one of {', '.join(choices)}")


def _run(
    motion: Motion,
    clip: Clip,
    embeddings: _Embeddings,
    method: str,
    *,
    embedding: str,
    features: str,
    count: int | None,
    key_rate: float | None,
    max_error: float | None,
    error_measure: str,
    rebuild: str,
    keep_reference_frame: bool,
    selector_options: Mapping,
) -> Extraction:
    options = dict(selector_options)
    uses_embedding = method == "curves"
    if uses_embedding:
        embeddings.get(features, embedding)  # timed apart (it may be shared): added below
    t0 = time.perf_counter()
    select = _selector(clip, method, embeddings, embedding=embedding, features=features, options=options)
    if max_error is not None:
        from keyposes.selection.budget import fewest_keys, fewest_keys_max_error

        if not max_error > 0:
            raise ValueError(f"the error budget must be positive, got {max_error}")
        if method == "optimal" and error_measure == "max_abs" and set(options) <= {"features"}:
            # exact: the minimax programme gives the fewest keys whose largest channel error
            # (linear rebuild) is within the budget, with no search over counts
            keys = fewest_keys_max_error(clip.feature_matrix(features), max_error, norm="linf")
        else:
            keys = fewest_keys(select, _budget_error(clip, error_measure, rebuild), max_error, n_max=clip.n_frames)
    else:
        keys = select(count)
    ev = evaluate(clip, keys, rebuild=rebuild)
    params = {
        "budget": {"n_keys": count, "key_rate": key_rate, "max_error": max_error, "error_measure": error_measure},
        "rebuild": rebuild,
        "keep_reference_frame": keep_reference_frame,
        "selector": options,
    }
    seconds = time.perf_counter() - t0
    if uses_embedding:
        from keyposes.embedding import embedding_params

        params["embedding"] = embedding_params(embedding, **embeddings.options)
        emb_seconds = embeddings.seconds.get((features, embedding), 0.0)
        params["embedding_seconds"] = round(emb_seconds, 4)
        seconds += emb_seconds
    return _extraction(
        motion,
        clip,
        method,
        keys,
        ev,
        embedding=embedding if uses_embedding else None,
        features=features,
        Y=embeddings.cache[(features, embedding)] if uses_embedding else None,
        params=params,
        random_state=embeddings.random_state,
        seconds=seconds,
    )


def _prepare(motion, clip, *, features, rebuild, keep_reference_frame, n_keys, key_rate, max_error):
    _check_choice(features, FEATURES, "features")
    _check_choice(rebuild, REBUILDS, "rebuild")
    if clip is None:
        from keyposes.features import make_clip

        clip = make_clip(motion, keep_reference_frame=keep_reference_frame)
    count = resolve_count(clip.n_frames, n_keys=n_keys, key_rate=key_rate)
    if max_error is not None and count is not None:
        raise ValueError("give a number of keys, a key rate or an error budget, not two of them")
    return clip, count


def extract(
    motion: Motion,
    *,
    method: str = "curves",
    embedding: str = "tsne",
    features: str = "channels",
    n_keys: int | None = None,
    key_rate: float | None = None,
    max_error: float | None = None,
    error_measure: str = "position_max_cm",
    rebuild: str = "slerp",
    keep_reference_frame: bool = False,
    random_state: int = 0,
    embedding_options: Mapping | None = None,
    selector_options: Mapping | None = None,
    progress: Callable | None = None,
    clip: Clip | None = None,
) -> Extraction:
    """Pick key frames of ``motion`` and measure what they keep.

    Parameters
    ----------
    motion : Motion
    method : str
        A selector name: ``"curves"`` (the paper's method) or any of
        :data:`keyposes.selection.SELECTORS`.
    embedding, features : str
        For ``"curves"``: the embedding (``"tsne"``, ``"pca"``, ``"isomap"``) of which
        feature matrix (``"channels"``, ``"positions"``, ``"quaternions"``).
    n_keys, key_rate, max_error : optional
        One budget at most. None of them: the method's own count (``"curves"`` only).
        ``max_error``: the fewest keys whose ``error_measure`` stays within it
        (centimetres for the ``position_*`` measures, channel units for ``mae``/``max_abs``).
    error_measure : str
        One of :data:`BUDGET_MEASURES`, for ``max_error``.
    rebuild : {"slerp", "linear"}
        How joint positions are rebuilt for the errors in centimetres.
    keep_reference_frame : bool
        Keep the converter's T-pose first frame (left out by default, as in the paper).
    random_state : int
        Seed of the embedding.
    embedding_options, selector_options : mapping, optional
        Passed to :func:`keyposes.embedding.embed` and to the selector.
    progress : callable, optional
        Progress callback for long t-SNE runs.
    clip : Clip, optional
        The clip's arrays when the caller has them already (must come from ``motion``).

    Returns
    -------
    Extraction
    """
    clip, count = _prepare(
        motion, clip, features=features, rebuild=rebuild, keep_reference_frame=keep_reference_frame,
        n_keys=n_keys, key_rate=key_rate, max_error=max_error,
    )
    embeddings = _Embeddings(clip, random_state, dict(embedding_options or {}), progress)
    return _run(
        motion, clip, embeddings, method, embedding=embedding, features=features, count=count,
        key_rate=key_rate, max_error=max_error, error_measure=error_measure, rebuild=rebuild,
        keep_reference_frame=keep_reference_frame, selector_options=selector_options or {},
    )


def method_names(methods: Sequence[str], embeddings: Sequence[str]) -> list[str]:
    """Result names: ``"curves"`` becomes ``"curves:<embedding>"`` for each embedding."""
    names = []
    for m in methods:
        if m == "curves":
            names.extend(f"curves:{e}" for e in embeddings)
        else:
            names.append(m)
    return names


def compare(
    motion: Motion,
    *,
    methods: Sequence[str] = DEFAULT_METHODS,
    embeddings: Sequence[str] = ("tsne",),
    features: str = "channels",
    keys_from: str | None = None,
    n_keys: int | None = None,
    key_rate: float | None = None,
    max_error: float | None = None,
    error_measure: str = "position_max_cm",
    rebuild: str = "slerp",
    keep_reference_frame: bool = False,
    random_state: int = 0,
    embedding_options: Mapping | None = None,
    selector_options: Mapping[str, Mapping] | None = None,
    error_curves: bool = False,
    progress: Callable | None = None,
) -> Comparison:
    """Every method on one clip at the same number of keys, as the paper's Table 2.

    The count is ``n_keys`` or ``key_rate`` when given; with ``max_error`` each method
    gets the fewest keys that meet the budget; otherwise the count the method named by
    ``keys_from`` chooses by itself (default: the paper's method on the first embedding,
    as in the paper).

    ``selector_options`` maps a method name to its options. With ``error_curves`` the
    error-versus-keys curve (MAE of the paper's linear rebuild) of every method is computed
    on a grid of counts up to 10 % of the frames.

    ``optimal`` minimises the total squared channel error of the linear rebuild, so its
    ``mae`` is not always the smallest, but its squared error is.
    """
    clip, count = _prepare(
        motion, None, features=features, rebuild=rebuild, keep_reference_frame=keep_reference_frame,
        n_keys=n_keys, key_rate=key_rate, max_error=max_error,
    )
    embeddings = list(embeddings)
    for e in embeddings:
        from keyposes.embedding import EMBEDDINGS

        _check_choice(e, EMBEDDINGS, "embedding")
    if "curves" in methods and not embeddings:
        raise ValueError("the method 'curves' needs at least one embedding")
    skipped = {}
    if clip.quaternions is None and "quaternion" in methods:
        # marker data has no joint rotations to measure a quaternion distance on
        methods = [m for m in methods if m != "quaternion"]
        skipped["quaternion"] = "it needs joint rotations, and marker data has none"
    if features == "quaternions" and clip.quaternions is None:
        raise ValueError("marker data has no joint rotations: use --features positions or channels")
    names = method_names(methods, embeddings)
    if not names:
        raise ValueError("no method left to compare")
    cache = _Embeddings(clip, random_state, dict(embedding_options or {}), progress)
    sel_opts = dict(selector_options or {})
    common = dict(
        features=features, key_rate=key_rate, max_error=max_error, error_measure=error_measure,
        rebuild=rebuild, keep_reference_frame=keep_reference_frame,
    )

    def run(name, n):
        method, _, emb = name.partition(":")
        return _run(
            motion, clip, cache, method, embedding=emb or (embeddings[0] if embeddings else "tsne"),
            count=n, selector_options=sel_opts.get(method, {}), **common,
        )

    results: dict[str, Extraction] = {}
    if count is None and max_error is None:
        leader = keys_from or (names[0] if names and names[0].startswith("curves") else None)
        if leader is None:
            raise ValueError("give a number of keys, a key rate or an error budget (or include 'curves')")
        if leader == "curves":
            leader = f"curves:{embeddings[0] if embeddings else 'tsne'}"
        results[leader] = run(leader, None)
        count = results[leader].record["n_keys"]
    for name in names:
        if name not in results:
            results[name] = run(name, count)
    results = {name: results[name] for name in names if name in results} | {
        k: v for k, v in results.items() if k not in names
    }
    curves_out = _error_curves(clip, cache, results, sel_opts, features=features) if error_curves else {}
    record = {
        "source": motion.source,
        "n_frames": motion.n_frames,
        "frames_used": [clip.start, clip.start + clip.n_frames - 1],
        "n_keys": int(count) if count is not None else None,
        "results": {name: _summary(ex.record) for name, ex in results.items()},
    }
    if skipped:
        record["skipped"] = skipped
    if curves_out:
        record["error_curves"] = {k: {"n_keys": c.tolist(), "mae": e.tolist()} for k, (c, e) in curves_out.items()}
    return Comparison(
        source=motion.source,
        n_frames=motion.n_frames,
        n_keys=int(count) if count is not None else None,
        results=results,
        error_curves=curves_out,
        record=record,
    )


def _summary(record: dict) -> dict:
    e = record["errors"]
    return {
        "keys": record["keys"],
        "n_keys": record["n_keys"],
        "compression_ratio": record["compression_ratio"],
        "mae": e["mae"],
        "rmse": e["rmse"],
        "max_abs": e["max_abs"],
        "position_mean_cm": e["position_mean_cm"],
        "position_p99_cm": e["position_p99_cm"],
        "position_max_cm": e["position_max_cm"],
        "position_max_frame": e["position_max_frame"],
        "position_max_joint": e["position_max_joint"],
        "seconds": record["seconds"],
    }


def error_curve_counts(n_frames: int, *, max_rate: float = 0.10, n_points: int = 12) -> np.ndarray:
    """Counts at which error-versus-keys curves are sampled: 2 .. 10 % of the frames."""
    top = max(3, int(round(max_rate * n_frames)))
    return np.unique(np.linspace(2, min(top, n_frames), n_points).round().astype(np.int64))


def _error_curves(clip, cache, results, sel_opts, *, features) -> dict:
    from keyposes.reconstruction import interpolate

    counts = error_curve_counts(clip.n_frames)

    def mae(keys):
        return metrics.channel_errors(clip.channels, interpolate(clip.channels, keys), clip.rotation_columns)["mae"]

    out = {}
    for name, ex in results.items():
        method, _, emb = name.partition(":")
        opts = sel_opts.get(method, {})
        if method == "optimal" and not opts:
            # one dynamic programme gives the optimum for every count at once
            from keyposes.selection.optimal import optimal_path

            path = optimal_path(clip.channels, max_keys=int(counts[-1]))
            select = path.keys
        else:
            select = _selector(clip, method, cache, embedding=emb or "tsne", features=features, options=opts)
        out[name] = (counts, np.array([mae(select(int(n))) for n in counts]))
    return out
