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

__all__ = ["Budget", "check_n_keys", "n_keys_for_rate"]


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

    def __post_init__(self) -> None:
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
            if (isinstance(self.max_error, bool) or not isinstance(self.max_error, numbers.Real)
                    or not math.isfinite(self.max_error) or not self.max_error > 0):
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
