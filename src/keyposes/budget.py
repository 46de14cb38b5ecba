"""How many keys: :class:`Budget` (a count, a rate, an error limit or the method's own count)
and the rules of a count every selector shares (:func:`check_n_keys`, :func:`n_keys_for_rate`).

A settings-layer value: nothing here imports a selector, so ``Settings`` and the CLI can use it
without loading any selection code.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from keyposes.errors import SettingsError
from keyposes.metrics import MEASURES

__all__ = ["Budget", "FrameBudget", "check_n_keys", "n_keys_for_rate"]


def check_n_keys(n_keys, n_frames: int, *, name: str = "n_keys") -> int:
    """``n_keys`` as an int, or a :class:`~keyposes.errors.SettingsError` saying what is allowed.

    A count must be a whole number with ``2 <= n_keys <= n_frames`` (the first and the last
    frame are always keys, and no frame is a key twice).
    """
    if isinstance(n_keys, bool) or not isinstance(n_keys, numbers.Integral):
        if isinstance(n_keys, numbers.Real) and float(n_keys).is_integer():
            n_keys = int(float(n_keys))
        else:
            raise SettingsError(f"{name} must be a whole number, got {n_keys!r}")
    n_keys = int(n_keys)
    if n_frames < 2:
        raise SettingsError(f"a clip needs at least 2 frames to have key frames, this one has {n_frames}")
    if not 2 <= n_keys <= n_frames:
        raise SettingsError(f"{name} must be between 2 and the number of frames ({n_frames}), got {n_keys}")
    return n_keys


def n_keys_for_rate(key_rate: float, n_frames: int) -> int:
    """``round(key_rate * n_frames)``, halves up, at least 2 and at most ``n_frames``.

    Parameters
    ----------
    key_rate : float
        Fraction of the frames, ``0 < key_rate <= 1``.
    n_frames : int

    Examples
    --------
    >>> n_keys_for_rate(0.04, 343)
    14
    """
    if isinstance(key_rate, bool) or not isinstance(key_rate, numbers.Real) or not 0 < key_rate <= 1:
        raise SettingsError(f"key_rate must be a fraction of the frames in (0, 1], got {key_rate!r}")
    return int(min(n_frames, max(2, np.floor(key_rate * n_frames + 0.5))))


@dataclass(frozen=True)
class FrameBudget:
    """A budget in cm for some joints on some frames: ``joints`` within ``cm`` of the original on
    the file frames ``first .. last`` (both included), on top of the clip-wide budget.

    Attributes
    ----------
    joints : tuple of str
    first, last : int
        File frames.
    cm : float
        > 0.
    """

    joints: tuple[str, ...]
    first: int
    last: int
    cm: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(str(j) for j in self.joints))
        for name in ("first", "last"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0:
                raise SettingsError(f"a frame budget's {name} frame must be a whole number >= 0, got {v!r}")
        if self.last < self.first:
            raise SettingsError(f"a frame budget's last frame {self.last} comes before its first {self.first}")
        if (
            isinstance(self.cm, bool)
            or not isinstance(self.cm, numbers.Real)
            or not (math.isfinite(float(self.cm)) and float(self.cm) > 0)
        ):
            raise SettingsError(f"a frame budget must be a number of cm > 0, got {self.cm!r}")
        object.__setattr__(self, "cm", float(self.cm))


@dataclass(frozen=True)
class Budget:
    """How many keys: a count, a rate, an error limit, or none of them (the method's own count).

    Checked here and nowhere else.

    Attributes
    ----------
    n_keys : int, optional
        Number of keys, at least 2 (the first and last frames).
    key_rate : float, optional
        Keys as a fraction of the frames used, in (0, 1]; e.g. 0.04.
    max_error : float, optional
        The fewest keys whose ``measure`` stays within this, in the measure's unit
        (centimetres for the ``position_*`` measures, degrees and file units for ``mae`` and
        ``max_abs``). Positive.
    measure : str
        One of :data:`keyposes.metrics.MEASURES`, what ``max_error`` limits.
    frame_budgets : tuple of FrameBudget
        Per-frame budgets beside ``max_error`` (cm, with ``position_max_cm``): some joints
        within a tighter budget on some frames. Exact with ``method="optimal"``
        (docs/selectors.md, "Per-frame budgets"); ``--foot-drift`` adds one per contact span.

    Examples
    --------
    >>> Budget(key_rate=0.04).count(343)
    14
    >>> Budget(n_keys=1)
    Traceback (most recent call last):
    ...
    keyposes.errors.SettingsError: n_keys must be at least 2 (the first and last frames), got 1
    """

    n_keys: int | None = None
    key_rate: float | None = None
    max_error: float | None = None
    measure: str = "position_max_cm"
    frame_budgets: tuple[FrameBudget, ...] = ()

    def __post_init__(self) -> None:
        fbs = []
        for fb in self.frame_budgets:
            if isinstance(fb, FrameBudget):
                fbs.append(fb)
            elif isinstance(fb, dict):
                fbs.append(FrameBudget(**{k: tuple(v) if isinstance(v, list) else v for k, v in fb.items()}))
            else:
                fbs.append(FrameBudget(*fb))
        object.__setattr__(self, "frame_budgets", tuple(fbs))
        if self.frame_budgets and (self.max_error is None or self.measure != "position_max_cm"):
            raise SettingsError(
                "per-frame budgets go with a cm budget on the worst joint error (max_error with "
                "measure position_max_cm)"
            )
        given = [v for v in (self.n_keys, self.key_rate, self.max_error) if v is not None]
        if len(given) > 1:
            raise SettingsError("give one of n_keys, key_rate and max_error (--keys, --rate, --max-error)")
        if self.n_keys is not None:
            if isinstance(self.n_keys, bool) or not isinstance(self.n_keys, numbers.Integral):
                raise SettingsError(f"n_keys must be a whole number, got {self.n_keys!r}")
            if self.n_keys < 2:
                raise SettingsError(f"n_keys must be at least 2 (the first and last frames), got {self.n_keys}")
            object.__setattr__(self, "n_keys", int(self.n_keys))
        if self.key_rate is not None:
            n_keys_for_rate(self.key_rate, 2)  # the range check
            object.__setattr__(self, "key_rate", float(self.key_rate))
        if self.max_error is not None:
            if (
                isinstance(self.max_error, bool)
                or not isinstance(self.max_error, numbers.Real)
                or not math.isfinite(self.max_error)
                or not self.max_error > 0
            ):
                raise SettingsError(f"max_error must be a positive number, got {self.max_error!r}")
            object.__setattr__(self, "max_error", float(self.max_error))
        if self.measure not in MEASURES:
            raise SettingsError(f"unknown error measure {self.measure!r}; choose one of {', '.join(MEASURES)}")

    def count(self, n_frames: int) -> int | None:
        """The number of keys for a clip of ``n_frames``, or ``None`` (an error budget or the
        method's own count). Raises ``SettingsError`` when the count exceeds the frames."""
        if self.key_rate is not None:
            if n_frames < 2:
                check_n_keys(2, n_frames)
            return n_keys_for_rate(self.key_rate, n_frames)
        if self.n_keys is None:
            return None
        return check_n_keys(self.n_keys, n_frames)
