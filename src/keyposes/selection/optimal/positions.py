"""The position-space optimum: key frames judged where a viewer sees them, exactly.

Costs are those of :mod:`keyposes.selection.optimal.position_cost` (joint positions in cm under the
played slerp rebuild, ``reconstruction.rebuilt_positions(clip, keys, mode="slerp")``, or the nlerp
one, what Blender plays, with a model built with ``rebuild="nlerp"``; with per-joint weights).
Two programmes:

:func:`fewest_keys`
    The fewest keys such that every counted joint on every frame is within its budget
    (``w_k e_tk <= E``). A breadth-first search over frames: ``i -> j`` is an edge when the
    segment meets the budget; the first level that reaches the last frame gives the fewest
    keys. Every edge that could exist is tried: from each start, ends are scanned up to the
    proved length ``L(i)`` of :func:`~keyposes.selection.optimal.position_cost.start_lengths` and
    while the root's slope cone is not empty (both proofs in that module), skipping ends
    already reached at an earlier level (a shortest path never needs them again). So the
    keys meet the budget, and no smaller key set does: ``exact`` is True.

:func:`position_path`
    For every count ``2 .. max_keys`` at once, the keys minimising the worst weighted joint
    error (``"max"``) or the total weighted squared joint error (``"sse"``):
    ``best(k, j) = min_i best(k - 1, i) (max or +) c(i, j)``. For each end ``j`` the starts are
    tried nearest first (``i = j - 1`` first, a segment without interior); a start is costed
    only while its prefix can still win, the cost stopping as soon as it reaches the best so
    far; the scan stops when the bound from the end frame (witness (3) of
    :mod:`position_cost` with the threshold that would still improve, global caps) or the
    root's slope cone proves that no earlier start can win. Nothing that could win is
    skipped, so every ``best(k, j)`` is exact.

See ``docs/selectors.md`` ("optimal in joint positions") for the argument and the timings.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from keyposes.budget import check_n_keys
from keyposes.clip import Clip
from keyposes.errors import CapNotCertifiedWarning
from keyposes.selection.optimal._common import backtrack, segment_cap
from keyposes.selection.optimal._position_kernels import (
    _bfs,
    _layers,
    _no_long_segment_below,
    _scan_state,
    _workspace,
)
from keyposes.selection.optimal.joint_groups import budget_weights
from keyposes.selection.optimal.position_cost import (
    REBUILDS,
    PositionModel,
    _check_budget,
    _check_spacing,
    _objective,
    keys_cost,
    position_model,
    position_model_from_arrays,
)

if TYPE_CHECKING:
    from keyposes.selection.optimal.cubic import FewestCubicKeys

__all__ = [
    "MEASURE",
    "OPTIONS",
    "FewestKeys",
    "PositionPath",
    "by_count",
    "by_count_path",
    "check_options",
    "fewest",
    "fewest_keys",
    "position_path",
]

#: The error measure :func:`fewest` answers exactly (the worst joint error in cm).
MEASURE = "position_max_cm"
#: The options of the registry adapters below.
OPTIONS = ("objective", "max_segment", "groups", "joints", "exclude")

# lengths at which the tail bound is tried, and its tiers, grow by this factor
_RATIO = 1.5


@dataclass(frozen=True, eq=False)
class FewestKeys:
    """The fewest keys within a position budget.

    Attributes
    ----------
    keys : ndarray of int64
        Sorted, with the first and last frame.
    max_error : float
        The budget ``E`` on the weighted joint error ``w_k e_tk`` (cm when every weight is 1).
    error : float
        The worst weighted joint error of ``keys`` (<= ``max_error``).
    exact : bool
        True: no key set with fewer keys meets the budget (always without ``max_segment``, see
        the module notes; with it, when no scan was cut short by the cap).
    counted_joints : tuple of str
        The joints with a positive weight: the ones the budget applies to.
    weights : ndarray of shape (n_joints,)
    segments_costed : int
        Segments whose error was evaluated (the rest were ruled out by the bounds).
    """

    keys: np.ndarray
    max_error: float
    error: float
    exact: bool
    counted_joints: tuple[str, ...]
    weights: np.ndarray
    segments_costed: int

    @property
    def n_keys(self) -> int:
        return int(self.keys.shape[0])


def fewest_keys(
    clip: Clip | PositionModel,
    max_error: float,
    *,
    weights=None,
    max_segment: int | None = None,
    frame_budgets=None,
    min_spacing: int = 1,
) -> FewestKeys:
    """The fewest keys with every counted joint within budget on every frame, exactly.

    Parameters
    ----------
    clip : Clip or PositionModel
        A clip with a skeleton (or the model already built from one, to reuse it).
    max_error : float
        ``E``: every frame and counted joint must have ``w_k e_tk <= E`` (cm with unit weights).
    weights : array_like of shape (n_joints,), optional
        Per-joint weights (ignored when a model is given); see
        :func:`keyposes.selection.optimal.joint_groups.budget_weights` for per-group budgets.
    max_segment : int, optional
        Longest segment tried, in frames (default: no limit, always exact). With a limit the
        keys still meet the budget (every segment is checked), but their number is only an
        upper bound on the fewest: ``exact`` is True only when every scan was ended by a proof
        (cone or tail bound) before the cap, so no longer segment could have met the budget.
        The cost is at most ``n x max_segment`` segment scans.
    frame_budgets : array_like of shape (n_frames, n_joints), optional
        Per-frame budgets in cm beside ``max_error`` (``inf`` where none applies; ignored
        when a model is given, which carries its own): joint ``k`` at frame ``t`` within
        ``min(E / w_k, B_tk)``. Still exact (docs/selectors.md, "Per-frame budgets").
    min_spacing : int
        No two keys closer than this many frames; exact too (the search keeps only segments
        at least this long). A ``ValueError`` when no such key set meets the budget.

    Returns
    -------
    FewestKeys
    """
    budget = _check_budget(max_error)
    model = (
        clip
        if isinstance(clip, PositionModel)
        else position_model(
            clip, weights, frame_budgets=frame_budgets, max_error=budget if frame_budgets is not None else None
        )
    )
    n = model.n_frames
    if n < 2:
        raise ValueError(f"a clip needs at least 2 frames to have key frames, this one has {n}")
    max_seg = segment_cap(max_segment, n)
    gap = _check_spacing(min_spacing)
    root = np.ascontiguousarray(model.positions[:, 0, :])
    parent, costed, uncut = _bfs(
        model.kernel_args(),
        root,
        model.bound_args("max"),
        _scan_state(model.n_joints),
        _workspace(model.n_joints),
        budget,
        _RATIO,
        max_seg,
        gap,
    )
    if parent[n - 1] < 0:
        raise ValueError(
            f"no key set with keys at least {gap} frames apart keeps every joint within the {budget:g} cm budget"
        )
    keys = [n - 1]
    while keys[-1] != 0:
        keys.append(int(parent[keys[-1]]))
    k = np.array(keys[::-1], dtype=np.int64)
    err = keys_cost(model, k, objective="max")
    return FewestKeys(k, budget, err, bool(uncut), model.counted, model.weights.copy(), int(costed))


# ---------------------------------------------------------------------------------------
# Every count at once


@dataclass(frozen=True, eq=False)
class PositionPath:
    """The position-space optimum for every count from 2 to ``max_keys``.

    Attributes
    ----------
    objective : str
        ``"max"`` (worst weighted joint error, cm) or ``"sse"`` (total weighted squared
        joint error over every frame and joint, cm^2).
    errors : ndarray of shape (max_keys + 1,)
        ``errors[k]``, the optimum with ``k`` keys over segments of at most ``max_segment``
        frames (``nan`` for ``k < 2``, ``inf`` where such segments cannot cover the clip).
    exact_counts : ndarray of shape (max_keys + 1,), bool
        ``exact_counts[k]``: ``errors[k]`` is proved to be the optimum over *all* key sets
        (every longer segment provably costs more than ``errors[k]``; always when
        ``max_segment`` covers the clip).
    max_segment : int
        Longest segment the programme considered, in frames.
    counted_joints : tuple of str
    n_frames : int
    segments_costed : int
        Segment evaluations run (each stops once the segment cannot win).
    """

    objective: str
    errors: np.ndarray
    exact_counts: np.ndarray
    max_segment: int
    counted_joints: tuple[str, ...]
    n_frames: int
    segments_costed: int
    _back: np.ndarray

    @property
    def max_keys(self) -> int:
        return self.errors.shape[0] - 1

    @property
    def exact(self) -> bool:
        """Whether every count 2..max_keys is proved optimal."""
        return bool(np.all(self.exact_counts[2:]))

    def keys(self, n_keys: int) -> np.ndarray:
        """The optimal keys for ``n_keys`` (2 <= n_keys <= max_keys), sorted int64."""
        n_keys = check_n_keys(n_keys, self.n_frames)
        if n_keys > self.max_keys:
            raise ValueError(f"n_keys={n_keys} exceeds max_keys={self.max_keys} of this path")
        if not np.isfinite(self.errors[n_keys]):
            raise ValueError(
                f"{n_keys} keys cannot cover {self.n_frames} frames with segments of at most "
                f"{self.max_segment} frames: raise max_segment"
            )
        return backtrack(self._back, self.n_frames, n_keys)


def _certify(model: PositionModel, errors: np.ndarray, sse: bool, max_seg: int) -> np.ndarray:
    """exact_counts: the counts whose optimum no segment longer than ``max_seg`` can beat."""
    exact = np.zeros(errors.shape[0], dtype=bool)
    finite = np.isfinite(errors)
    finite[:2] = False
    if max_seg >= model.n_frames - 1:
        exact[2:] = finite[2:]
        return exact
    vals = np.unique(errors[finite])
    if vals.size == 0:
        return exact
    bd = model.bound_args("sse" if sse else "max")
    st = _scan_state(model.n_joints)
    ws = _workspace(model.n_joints)
    root = np.ascontiguousarray(model.positions[:, 0, :])

    def certified(v: float) -> bool:
        return bool(_no_long_segment_below(model.kernel_args(), root, bd, st, ws, sse, float(v), max_seg, _RATIO))

    # a larger threshold is harder to certify: bisect for the largest certified value
    lo, hi = -1, vals.size
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if certified(float(vals[mid])):
            lo = mid
        else:
            hi = mid
    if lo >= 0:
        exact[finite] = errors[finite] <= vals[lo]
    return exact


def position_path(
    clip: Clip | PositionModel, *, max_keys: int, objective: str = "max", weights=None, max_segment: int | None = None
) -> PositionPath:
    """The position-space optimum for every count from 2 to ``max_keys``, in one pass.

    Parameters
    ----------
    clip : Clip or PositionModel
    max_keys : int
        ``2 <= max_keys <= n_frames``.
    objective : {"max", "sse"}
        Worst weighted joint error (cm), or the total weighted squared joint error (cm^2).
    weights : array_like of shape (n_joints,), optional
        As :func:`fewest_keys`.
    max_segment : int, optional
        Longest segment considered, in frames (default: no limit, every count exact, at up to
        O(n^2) segment evaluations for the small counts). With a limit, ``errors`` are the
        optimum over such segments, and ``exact_counts`` says for which counts that is proved to
        be the optimum over all key sets (every longer segment provably costs more).

    Returns
    -------
    PositionPath
    """
    sse = _objective(objective)
    model = clip if isinstance(clip, PositionModel) else position_model(clip, weights)
    n = model.n_frames
    max_keys = check_n_keys(max_keys, n, name="max_keys")
    max_seg = segment_cap(max_segment, n)
    root = np.ascontiguousarray(model.positions[:, 0, :])
    errors, back, costed = _layers(
        model.kernel_args(),
        root,
        model.bound_args(objective),
        _scan_state(model.n_joints),
        _workspace(model.n_joints),
        max_keys,
        sse,
        max_seg,
        max_seg >= n - 1,
        _RATIO,
    )
    exact = _certify(model, errors, sse, max_seg)
    return PositionPath(objective, errors, exact, max_seg, model.counted, n, int(costed), back)


# ---------------------------------------------------------------------------------------
# Registry adapters: what the selection front door calls. ``x`` is anything with the
# attributes ``skeleton``, ``positions`` (cm) and ``quaternions`` (the registry's Inputs).


def _model(x, max_error: float, groups, joints, exclude, frame_budgets=None, rebuild: str = "slerp") -> PositionModel:
    if getattr(x, "skeleton", None) is None or getattr(x, "quaternions", None) is None:
        raise ValueError("the position-space optimum needs a skeleton (marker data has no joint rotations)")
    weights = None
    if groups or joints or exclude:
        weights = budget_weights(x.skeleton, max_error, groups=groups, joints=joints, exclude=exclude).weights
    return position_model_from_arrays(
        x.skeleton,
        x.positions,
        x.quaternions,
        weights,
        frame_budgets=frame_budgets,
        max_error=max_error if frame_budgets is not None else None,
        rebuild=rebuild,
    )


def _linear_rebuild(x) -> str:
    """The rebuild the position objectives play for ``x`` (``Inputs.played``): slerp or nlerp."""
    played = getattr(x, "played", "slerp")
    if played == "cubic":
        raise ValueError(
            "the position objectives choose linear keys (slerp or nlerp); for cubic keys give a cm "
            "budget (--max-error), which is met with the fewest cubic keys"
        )
    return played


def check_options(options) -> None:
    """Refuse option values the adapters cannot use (``ValueError`` naming the option)."""
    if "objective" in options:
        _objective(options["objective"])
    m = options.get("max_segment")
    if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
        raise ValueError(f"max_segment must be a positive whole number of frames, got {m!r}")


def by_count(
    x, max_keys: int, /, *, objective: str = "max", max_segment: int | None = None, groups=None, joints=None, exclude=()
):
    """Every count in one pass: ``n_keys -> keys`` for ``2 <= n_keys <= max_keys``. Weights
    from ``groups``/``joints``/``exclude`` are relative to a 1 cm default budget."""
    return by_count_path(
        x, max_keys, objective=objective, max_segment=max_segment, groups=groups, joints=joints, exclude=exclude
    ).keys


def by_count_path(
    x, max_keys: int, /, *, objective: str = "max", max_segment: int | None = None, groups=None, joints=None, exclude=()
) -> PositionPath:
    """As :func:`by_count`, the whole :class:`PositionPath` (with ``exact_counts``)."""
    return position_path(
        _model(x, 1.0, groups, joints, exclude, rebuild=_linear_rebuild(x)),
        max_keys=max_keys,
        objective=objective,
        max_segment=max_segment,
    )


def fewest(
    x,
    max_error: float,
    measure: str,
    /,
    *,
    objective: str = "max",
    max_segment: int | None = None,
    groups=None,
    joints=None,
    exclude=(),
    frame_budgets=None,
    min_spacing: int = 1,
):
    """The exact fewest keys for ``measure == "position_max_cm"``, else ``None`` (the caller then
    searches counts). ``groups``/``joints``/``exclude`` set per-part budgets beside ``max_error``
    (see :func:`keyposes.selection.optimal.joint_groups.budget_weights`); ``frame_budgets`` and
    ``min_spacing`` as :func:`fewest_keys`."""
    played = getattr(x, "played", "slerp")
    if measure != MEASURE or played not in (*REBUILDS, "cubic"):
        return None  # an Euler-channel rebuild: the caller searches counts
    found: FewestKeys | FewestCubicKeys
    if played == "cubic":
        from keyposes.selection.optimal.cubic import fewest_cubic_keys

        found = fewest_cubic_keys(
            _model(x, max_error, groups, joints, exclude, frame_budgets),
            max_error,
            max_segment=max_segment,
            min_spacing=min_spacing,
        )
    else:
        found = fewest_keys(
            _model(x, max_error, groups, joints, exclude, frame_budgets, rebuild=played),
            max_error,
            max_segment=max_segment,
            min_spacing=min_spacing,
        )
    if not found.exact:
        warnings.warn(
            f"optimal with max_segment={max_segment}: the {found.n_keys} keys meet the {max_error:g} cm "
            "budget, but fewer keys with a longer segment might too (an upper bound on the fewest; raise "
            "--max-segment or drop it for the exact fewest)",
            CapNotCertifiedWarning,
            stacklevel=2,
        )
    return found.keys
