"""One clip, one method: :func:`extract`. The CLI, batch runs and the report go through here
(several methods on one clip: :func:`keyposes.comparison.compare`).

The stages, in order: the frames used (:func:`keyposes.features.make_clip`), the embedding
when the selector needs one (cached per settings, :class:`Embeddings`), the selection
(:func:`keyposes.selection.select`, the one door), the rebuild and its errors
(:func:`keyposes.evaluation.evaluate`), and the :class:`~keyposes.result.Result`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray

from keyposes.clip import NO_POSITIONS, Clip
from keyposes.embedding import embed, embedding, min_frames
from keyposes.errors import SettingsError
from keyposes.evaluation import error_of_keys, evaluate
from keyposes.features import make_clip
from keyposes.key_constraints import resolve
from keyposes.metrics import POSITION_MEASURES
from keyposes.motion import Motion
from keyposes.result import Extraction, Result
from keyposes.selection import Rules, inputs_for, select
from keyposes.selection.curves import DEFAULT_SMOOTHING, characteristic_curves
from keyposes.settings import Settings, frame_range

__all__ = ["HINT_METHODS", "Embeddings", "check_fits", "clip_range", "extract", "keys_by_other_methods"]

Progress = Callable[[int, int], Any]


class Embeddings:
    """The embeddings of one clip, each computed once per (features, embedding, seed, options).

    Parameters
    ----------
    clip : Clip
    progress : callable(iteration, n_iterations), optional
        Progress of long t-SNE runs.
    """

    def __init__(self, clip: Clip, progress: Progress | None = None):
        self.clip = clip
        self.progress = progress
        self._cache: dict[tuple, tuple[NDArray[np.float64], float]] = {}

    def get(self, settings: Settings) -> tuple[NDArray[np.float64], float]:
        """``(Y, seconds)``: the embedding of shape (n_frames, n_components) of the frames
        used, and the seconds it took when it was computed."""
        key = (settings.features, settings.embedding, settings.random_state, settings.embedding_options)
        if key not in self._cache:
            t0 = time.perf_counter()
            options = dict(settings.embedding_options)
            if embedding(settings.embedding).reports_progress and self.progress is not None:
                options["progress"] = self.progress  # the others report only (1, 1)
            Y = embed(
                self.clip.feature_matrix(settings.features),
                settings.embedding,
                random_state=settings.random_state,
                **options,
            )
            self._cache[key] = (Y, time.perf_counter() - t0)
        return self._cache[key]


def clip_range(motion: Motion, settings: Settings) -> dict[str, int | None]:
    """The ``start``/``stop`` of :func:`~keyposes.features.make_clip` for ``settings.frames``."""
    start, stop = frame_range(settings.frames, motion.n_frames)
    return {"start": start, "stop": stop}


def check_fits(clip: Clip, settings: Settings, motion: Motion | None = None) -> None:
    """Refuse settings that cannot work on this clip (``SettingsError``), before any work.

    A count above the frames used says when the reference (T-pose) frame was left out, and
    how to keep it, since the file has one frame more than the clip."""
    try:
        settings.budget.count(clip.n_frames)
    except SettingsError as exc:
        if motion is not None and motion.reference_frame == clip.start - 1 == 0 and settings.budget.n_keys is not None:
            raise SettingsError(
                f"{exc}: the file has {motion.n_frames} frames, but its reference (T-pose) frame 0 is left out "
                "(keep it with --keep-reference-frame)"
            ) from None
        raise
    if settings.features == "quaternions" and clip.quaternions is None:
        raise SettingsError("marker data has no joint rotations: use --features positions or channels")
    if not clip.positions_known:
        if settings.features == "positions":
            raise SettingsError(
                f"--features positions: {NO_POSITIONS}; choose keys in rotation space "
                "(--features quaternions or channels)"
            )
        if settings.budget.max_error is not None and settings.budget.measure in POSITION_MEASURES:
            raise SettingsError(
                f"error measure {settings.budget.measure}: {NO_POSITIONS}; or budget a channel "
                "measure (--error-measure mae or max_abs)"
            )


@contextmanager
def naming(source: str | None) -> Iterator[None]:
    """A setting refused for this clip names the clip's file."""
    try:
        yield
    except SettingsError as exc:
        raise SettingsError(f"{source}: {exc}" if source else str(exc)) from None


def extract(
    motion: Motion,
    settings: Settings | None = None,
    *,
    clip: Clip | None = None,
    embeddings: Embeddings | None = None,
    progress: Progress | None = None,
) -> Extraction:
    """Pick the key frames of ``motion`` and measure what they keep.

    Parameters
    ----------
    motion : Motion
    settings : Settings, optional
        Method, budget and everything else; the default is the paper's method with its own
        count.
    clip : Clip, optional
        The arrays of the frames used, when the caller has them (must come from ``motion``
        with ``settings.keep_reference_frame``).
    embeddings : Embeddings, optional
        A cache shared between runs on the same clip.
    progress : callable(iteration, n_iterations), optional
        Progress of long t-SNE runs.

    Returns
    -------
    Extraction
        ``.result`` (keys in file numbering, errors, settings) and the arrays of the frames
        used for figures.

    Raises
    ------
    SettingsError
        Settings that do not fit this clip, naming its file.

    Examples
    --------
    >>> import keyposes as kp
    >>> motion = kp.read(kp.sample_path())
    >>> ex = kp.extract(motion, kp.Settings(method="optimal", budget=kp.Budget(n_keys=10)))
    >>> ex.result.keys[0], ex.result.keys[-1], ex.result.n_keys
    (1, 343, 10)
    >>> round(ex.result.errors.position_max_cm, 1), ex.result.errors.position_max_joint
    (26.2, 'LeftToeBase')
    """
    settings = Settings() if settings is None else settings
    with naming(motion.source):
        if clip is None:
            clip = make_clip(motion, keep_reference_frame=settings.keep_reference_frame, **clip_range(motion, settings))
        check_fits(clip, settings, motion)
        Y, embedding_seconds = None, None
        # A static trial (one frame), or a clip too short to embed when no count is asked: every
        # frame is a key (nothing to choose between; the lossless answer) instead of a refusal.
        too_short = settings.embeds and clip.n_frames < min_frames(
            settings.embedding, settings.embedding_options.get("n_components", 3)
        )
        single = clip.n_frames == 1 or (too_short and settings.budget.count(clip.n_frames) is None)
        if settings.embeds and not single:
            embeddings = embeddings or Embeddings(clip, progress)
            Y, embedding_seconds = embeddings.get(settings)
        t0 = time.perf_counter()
        interpolation = getattr(settings, "interpolation", "linear")
        contacts = None
        if single:  # every frame is its own key: nothing is interpolated
            keys = np.arange(clip.n_frames, dtype=np.int64)
            interpolation = "linear"
        else:
            played = "cubic" if interpolation == "cubic" else settings.rebuild
            x = inputs_for(clip, settings.method, features=settings.features, embedding=Y, played=played)
            budget = settings.budget
            found = resolve(settings.constraints, clip, frame_budgets=budget.frame_budgets)
            n_joints = clip.positions.shape[1]
            rules = Rules(
                forced=found.forced, min_spacing=found.min_spacing or 1, frame_budgets=found.frame_matrix(n_joints)
            )
            error = None
            if budget.max_error is not None:
                error = error_of_keys(
                    clip,
                    budget.measure,
                    rebuild=settings.rebuild,
                    interpolation=interpolation,
                    budgets=found.budget_matrix(n_joints, budget.max_error),
                )
            keys = select(x, settings.method, budget, error=error, rules=rules, **settings.selector_options)
            contacts = found.contacts
        ev = evaluate(clip, keys, rebuild=settings.rebuild, interpolation=interpolation, contacts=contacts)
    seconds = time.perf_counter() - t0 + (embedding_seconds or 0.0)
    curves = None
    if Y is not None:
        smoothing = settings.selector_options.get("smoothing", DEFAULT_SMOOTHING)
        curves = characteristic_curves(Y, fps=clip.fps, smoothing=smoothing)
    result = Result.of(motion, clip, keys, ev, settings, seconds=seconds, embedding_seconds=embedding_seconds)
    return Extraction(
        result=result,
        clip=clip,
        Y=Y,
        curves=curves,
        rebuilt_positions=ev.rebuilt_positions,
        channel_error=ev.channel_error,
        position_error=ev.position_error,
    )


#: Tried when an error budget keeps more than half the frames, to name a method needing fewer
#: (both rebuild the clip directly; greedy in a few hundredths of a second on 5000 frames).
HINT_METHODS = ("greedy", "optimal")


def keys_by_other_methods(ex: Extraction, motion: Motion, methods=HINT_METHODS) -> dict[str, int]:
    """The keys each of ``methods`` (other than ``ex``'s own) needs under ``ex``'s settings and
    budget, on the same clip; a method the settings do not suit is left out."""
    s = ex.result.settings
    out = {}
    for m in methods:
        if m == s.method:
            continue
        try:
            out[m] = extract(motion, s.replace(method=m, selector_options={}), clip=ex.clip).result.n_keys
        except SettingsError:  # e.g. features the method does not take
            continue
    return out
