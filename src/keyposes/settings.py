"""Every setting of a run in one frozen, validated, picklable value.

:class:`Settings` is built and checked here and nowhere else; the Python API, the CLI and
batch runs all pass one. What depends on the clip (a count above its frames, joint rotations
on marker data) is checked when the clip is known, by :func:`keyposes.pipeline.extract`.
"""

from __future__ import annotations

import dataclasses
import numbers
import os
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from keyposes.budget import Budget
from keyposes.clip import FEATURES
from keyposes.embedding import embedding, embedding_params
from keyposes.errors import SettingsError
from keyposes.reconstruction import MODES
from keyposes.selection import check_options, selector

__all__ = ["REBUILDS", "Budget", "Options", "Settings", "check_frames", "frame_range"]

#: How joint positions are rebuilt from the keys (:func:`keyposes.reconstruction.reconstruct`).
REBUILDS = MODES


class Options(Mapping[str, Any]):
    """A read-only, picklable mapping of option names to values (lists become tuples).

    Examples
    --------
    >>> o = Options({"kinds": ["extrema"]})
    >>> o["kinds"], o == {"kinds": ("extrema",)}
    (('extrema',), True)
    """

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Any] | None = None):
        self._items = {str(k): tuple(v) if isinstance(v, list) else v for k, v in dict(items or {}).items()}

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Options({self._items!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self._items) == dict(other)

    def __hash__(self) -> int:
        return hash(tuple(sorted((k, repr(v)) for k, v in self._items.items())))

    def __reduce__(self):
        return (Options, (self._items,))

    def to_dict(self) -> dict[str, Any]:
        """A plain dict, tuples as lists (JSON-ready)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self._items.items()}


def _choice(value: Any, choices: tuple[str, ...] | Mapping[str, Any], what: str) -> None:
    if value not in choices:
        raise SettingsError(f"unknown {what} {value!r}; choose one of {', '.join(choices)}")


def check_frames(frames: Any) -> tuple[int | None, int | None]:
    """``(first, last)`` file frames (inclusive) as ints, or a ``SettingsError``.

    Accepts a pair or the text ``"A:B"`` of ``--frames`` (either end may be left empty:
    ``":B"``, ``"A:"``; then ``None`` stands for the clip's first or last frame and is
    resolved by :func:`frame_range`).

    Examples
    --------
    >>> check_frames("10:200"), check_frames((0, 5))
    ((10, 200), (0, 5))
    """
    if isinstance(frames, str):
        a, sep, b = frames.partition(":")
        if not sep:
            raise SettingsError(f"--frames takes A:B (first and last file frame), got {frames!r}")
        try:
            pair: tuple[Any, Any] = (int(a) if a.strip() else None, int(b) if b.strip() else None)
        except ValueError:
            raise SettingsError(f"--frames takes whole numbers A:B, got {frames!r}") from None
    else:
        try:
            pair = tuple(frames)
        except TypeError:
            raise SettingsError(f"frames must be (first, last), got {frames!r}") from None
        if len(pair) != 2:
            raise SettingsError(f"frames must be (first, last), got {frames!r}")
    for v in pair:
        if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0):
            raise SettingsError(f"--frames takes file frame numbers (0 or more), got {frames!r}")
    first, last = (None if v is None else int(v) for v in pair)
    if first is not None and last is not None and last < first:
        raise SettingsError(f"--frames {first}:{last}: the last frame comes before the first")
    return (first, last)


def frame_range(frames: tuple[int | None, int | None] | None, n_frames: int) -> tuple[int | None, int | None]:
    """``(start, stop)`` slice bounds of :func:`keyposes.features.make_clip` for ``frames``
    (inclusive file frames) on a clip of ``n_frames``, or a ``SettingsError`` past its end."""
    if frames is None:
        return None, None
    first, last = frames
    if any(v is not None and v >= n_frames for v in frames):
        text = f"{'' if first is None else first}:{'' if last is None else last}"
        raise SettingsError(f"--frames {text}: the clip has frames 0 to {n_frames - 1}")
    return first, None if last is None else last + 1


@dataclass(frozen=True)
class Settings:
    """How to pick and measure the keys of a clip.

    Attributes
    ----------
    method : str
        A key of :data:`keyposes.selection.SELECTORS`; ``"curves"`` is the paper's method.
    embedding : str
        One of :data:`keyposes.embedding.EMBEDDINGS`, for the methods that embed the frames.
    features : str
        One of :data:`keyposes.clip.FEATURES`: what is embedded, or rebuilt by the methods
        that rebuild a feature matrix (``greedy``, ``optimal``).
    budget : Budget
        How many keys (a count, a rate, an error limit, or the method's own count).
    rebuild : str
        One of :data:`REBUILDS`: how joint positions are rebuilt for the errors in cm.
    keep_reference_frame : bool
        Keep the converter's T-pose first frame (left out by default, as in the paper).
    random_state : int or None
        Seed of the embedding.
    embedding_options, selector_options : mapping
        Passed to :func:`keyposes.embedding.embed` and to the selector.
    frames : (int, int) or None
        First and last file frame to work on (inclusive, file numbering: ``--frames A:B``);
        ``None`` for the whole clip. A reference frame inside the range is still left out
        unless ``keep_reference_frame``.

    Examples
    --------
    >>> s = Settings(method="optimal", budget=Budget(n_keys=20))
    >>> s.replace(method="uniform").method
    'uniform'
    >>> Settings(method="sampling")
    Traceback (most recent call last):
    ...
    keyposes.errors.SettingsError: unknown method 'sampling'; choose one of curves, uniform, ...
    """

    method: str = "curves"
    embedding: str = "tsne"
    features: str = "channels"
    budget: Budget = field(default_factory=Budget)
    rebuild: str = "slerp"
    keep_reference_frame: bool = False
    random_state: int | None = 0
    embedding_options: Mapping[str, Any] = field(default_factory=Options)
    selector_options: Mapping[str, Any] = field(default_factory=Options)
    frames: tuple[int | None, int | None] | None = None

    def __post_init__(self) -> None:
        entry = selector(self.method)
        embedding(self.embedding)  # a SettingsError listing the choices
        _choice(self.features, FEATURES, "features")
        _choice(self.rebuild, REBUILDS, "rebuild")
        if not isinstance(self.budget, Budget):
            raise SettingsError(f"budget must be a Budget, got {type(self.budget).__name__}")
        if not isinstance(self.keep_reference_frame, bool):
            raise SettingsError(f"keep_reference_frame must be true or false, got {self.keep_reference_frame!r}")
        if self.random_state is not None and (
            isinstance(self.random_state, bool) or not isinstance(self.random_state, numbers.Integral)
        ):
            raise SettingsError(f"random_state must be a whole number, got {self.random_state!r}")
        if self.frames is not None:
            object.__setattr__(self, "frames", check_frames(self.frames))
        object.__setattr__(self, "embedding_options", Options(self.embedding_options))
        object.__setattr__(self, "selector_options", Options(self.selector_options))
        check_options(self.method, self.selector_options)
        if self.features != "channels" and not {"features", "embedding"} & set(entry.needs):
            raise SettingsError(f"method {self.method!r} does not use --features (it works on its own inputs)")
        if self.embeds:
            self.embedding_params()  # checks the options against the embedding

    @property
    def embeds(self) -> bool:
        """Whether the method works on an embedding of the frames."""
        return "embedding" in selector(self.method).needs

    def embedding_params(self) -> dict[str, Any]:
        """Every setting of the embedding (defaults filled in), JSON-ready."""
        try:
            return embedding_params(self.embedding, **self.embedding_options)
        except SettingsError:
            raise
        except (TypeError, ValueError) as exc:
            raise SettingsError(str(exc)) from None

    def replace(self, **changes: Any) -> Settings:
        """A copy with ``changes``, checked again."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict that :meth:`from_dict` reads back.

        For a method that does not embed the frames the embedding settings (``embedding``,
        ``random_state``, ``embedding_options``) are left out: they played no part, and a
        record should not say a t-SNE ran. ``frames`` is there only when set.

        Examples
        --------
        >>> "embedding" in Settings(method="optimal").to_dict(), Settings().to_dict()["embedding"]
        (False, 'tsne')
        """
        d: dict[str, Any] = {
            "method": self.method,
            "embedding": self.embedding,
            "features": self.features,
            "budget": dataclasses.asdict(self.budget),
            "rebuild": self.rebuild,
            "keep_reference_frame": self.keep_reference_frame,
            "random_state": self.random_state,
            "embedding_options": Options(self.embedding_options).to_dict(),
            "selector_options": Options(self.selector_options).to_dict(),
        }
        if not self.embeds:
            for k in ("embedding", "random_state", "embedding_options"):
                del d[k]
        if self.frames is not None:
            d["frames"] = list(self.frames)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Settings:
        """Settings from a dict (as :meth:`to_dict` writes it, or a TOML file's tables).

        Raises ``SettingsError`` for a name that is not a setting.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise SettingsError(f"unknown setting(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
        values = dict(d)
        if values.get("frames") is not None:
            values["frames"] = tuple(values["frames"])
        if "budget" in values and not isinstance(values["budget"], Budget):
            b = values["budget"]
            if not isinstance(b, Mapping):
                raise SettingsError(f"budget must be a table, got {b!r}")
            fields = {f.name for f in dataclasses.fields(Budget)}
            bad = sorted(set(b) - fields)
            if bad:
                raise SettingsError(f"unknown budget setting(s) {', '.join(bad)}; known: {', '.join(sorted(fields))}")
            values["budget"] = Budget(**b)
        return cls(**values)

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Settings:
        """Settings from a TOML file, e.g.::

            method = "optimal"
            features = "positions"
            [budget]
            key_rate = 0.04

        Raises ``SettingsError`` naming the file, ``OSError`` when it cannot be read.
        """
        with open(path, "rb") as f:
            try:
                data = tomllib.load(f)
            except tomllib.TOMLDecodeError as exc:
                raise SettingsError(f"{os.fspath(path)}: {exc}") from None
        try:
            return cls.from_dict(data)
        except (SettingsError, TypeError) as exc:
            raise SettingsError(f"{os.fspath(path)}: {exc}") from None
