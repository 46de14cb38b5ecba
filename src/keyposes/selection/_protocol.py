"""What a selector is: the function, what it needs, what it can do beyond one count.

A selector is a :class:`Selector` in :data:`keyposes.selection.SELECTORS`. The pipeline reads
its ``needs`` to build the :class:`Inputs` (embedding the frames only when it is asked for)
and looks at its optional capabilities (``by_count``, ``fewest``, ``own_count``) as
attributes, never at its name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from keyposes.motion import Skeleton
from keyposes.options import Option, table

__all__ = ["INPUTS", "Inputs", "Selector"]

#: What a selector can ask for (:attr:`Selector.needs`).
INPUTS = ("embedding", "features", "positions", "quaternions")

Keys = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Inputs:
    """The arrays a selector works on; those it did not ask for are ``None``.

    Every array has one row per frame used (row 0 is the first frame used, not file frame 0).

    Attributes
    ----------
    n_frames : int
    fps : float
        Frames per second.
    skeleton : Skeleton or None
        The hierarchy (``None`` for marker data).
    embedding : ndarray of shape (n_frames, n_components) or None
        The low-dimensional embedding of the frames (``needs`` has ``"embedding"``).
    features : ndarray of shape (n_frames, n_features) or None
        The feature matrix of ``Settings.features``, e.g. the channels in degrees and file
        units (``needs`` has ``"features"``).
    positions : ndarray of shape (n_frames, n_joints, 3) or None
        World joint (or marker) positions, centimetres.
    quaternions : ndarray of shape (n_frames, n_joints, 4) or None
        Local joint rotations (w, x, y, z), sign-continuous; ``None`` for marker data.
    """

    n_frames: int
    fps: float
    skeleton: Skeleton | None = None
    embedding: NDArray[np.float64] | None = None
    features: NDArray[np.float64] | None = None
    positions: NDArray[np.float64] | None = None
    quaternions: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class Selector:
    """One entry of the selector registry.

    Attributes
    ----------
    select : callable
        ``select(inputs, n_keys, /, **options) -> keys``: sorted unique int64 rows of
        ``inputs``, the first and last included, exactly ``n_keys`` of them (``n_keys`` is
        ``None`` only for selectors with ``own_count``).
    needs : tuple of str
        Which of :data:`INPUTS` ``select`` reads (required: refused where the clip lacks one).
    uses : tuple of str
        Which of :data:`INPUTS` it reads when the clip has them (e.g. joint rotations for a
        position-space objective), ``None`` otherwise.
    options : tuple of Option
        The options ``select`` accepts, declared (:class:`keyposes.options.Option`: type, range
        or choices, default, unit, help, CLI flag); checked once, in ``Settings``, by
        :func:`keyposes.options.check`; the CLI's option groups and ``docs/options.md`` are made
        from them. A bare name is an option with no declared type or flag.
    check_options : callable, optional
        ``check_options(options)`` raises ``SettingsError`` for values that cannot work together
        (what one row of the table cannot say).
    summary : str
        A few words on the method, the title of its option group in ``--help``.
    own_count : bool
        ``select`` may be called with ``n_keys=None`` and then chooses its own count.
    by_count : callable, optional
        Every count in one pass: ``by_count(inputs, max_keys, /, **options)`` returns a
        function ``n_keys -> keys`` for every ``2 <= n_keys <= max_keys``.
    fewest : callable, optional
        An exact error budget: ``fewest(inputs, max_error, measure, /, **options)`` returns
        the fewest keys whose ``measure`` is within ``max_error``, or ``None`` when it cannot
        answer exactly for that measure and options (then the generic search runs).
    """

    select: Callable[..., Keys]
    needs: tuple[str, ...] = ()
    uses: tuple[str, ...] = ()
    options: tuple[Option, ...] = ()
    check_options: Callable[[Mapping[str, Any]], None] | None = None
    own_count: bool = False
    by_count: Callable[..., Callable[[int], Keys]] | None = None
    fewest: Callable[..., Keys | None] | None = None
    summary: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", table(self.options))
        unknown = [n for n in self.needs + self.uses if n not in INPUTS]
        if unknown:
            raise ValueError(f"unknown selector input(s) {', '.join(unknown)}; choose from {', '.join(INPUTS)}")

    @property
    def option_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.options)
