"""Forced keys: rows every selector's keys must hold (an animator's locked keys, contact
onsets and releases, jump apexes, the two ends of every hold).

Two ways to honour them, both pure functions of callables the door gives:

* **Exactly**, for a programme that is optimal per stretch of frames (the exact optima): a key
  set that holds every forced key splits at them into *sections* ``[f_i, f_{i+1}]`` whose
  segments never cross a forced key, and every error these programmes measure (a frame's
  rebuild error, hence a segment's cost) depends only on the frames of its own segment. So

  - the fewest keys within a per-frame bound is the union of each section's fewest
    (:func:`fewest_by_sections`): a smaller set would have fewer keys in some section, all
    within the bound there, contradicting that section's optimum;
  - the best ``K`` keys for a max objective are ``min`` over the counts ``k_s`` (summing to
    ``K + S - 1`` for ``S`` sections, the shared forced keys counted once) of
    ``max_s c_s(k_s)``, and for a summed objective of ``sum_s c_s(k_s)``, where ``c_s(k)`` is
    section ``s``'s optimum with ``k`` keys; :func:`combine_counts` solves that small
    knapsack exactly (O(S K^2)).

* **By merging**, for every other selector (:func:`merge_forced`): the selector's keys for the
  largest count whose union with the forced keys fits the budget, then, while keys are
  missing, the longest gap between keys split at its middle (ties: the earliest gap). Exactly
  ``K`` keys, every forced key among them. With a least spacing ``m``, keys closer than ``m``
  to the key before them (or to the next forced key) are dropped first (:func:`space_keys`),
  and a gap is split only where both halves keep ``m`` frames.

Frames here are rows of the clip (0 .. n_frames - 1).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from keyposes.errors import SettingsError

__all__ = [
    "combine_counts",
    "fewest_by_sections",
    "fill_gaps",
    "forced_rows",
    "merge_forced",
    "optimum_by_sections",
    "Rules",
    "sections",
    "select_with",
    "sliced",
    "space_keys",
]

KeysOfCount = Callable[[int], NDArray[np.int64]]


def forced_rows(forced: ArrayLike | None, n_frames: int, *, what: str = "forced key") -> NDArray[np.int64]:
    """The forced rows, sorted and unique, with the first and last row added.

    A row outside ``0 .. n_frames - 1`` or not a whole number is a ``SettingsError``."""
    rows = np.asarray([] if forced is None else forced)
    if rows.size and (rows.dtype.kind not in "iu" and not np.all(np.mod(rows.astype(float), 1) == 0)):
        raise SettingsError(f"a {what} must be a whole frame number, got {rows.tolist()}")
    rows = rows.astype(np.int64).reshape(-1)
    bad = rows[(rows < 0) | (rows >= n_frames)]
    if bad.size:
        raise SettingsError(f"{what} {int(bad[0])} is outside the {n_frames} frames used")
    return np.union1d(rows, [0, n_frames - 1]).astype(np.int64)


def check_count(n_keys: int, forced: NDArray[np.int64]) -> None:
    """Refuse a count below the number of forced keys (both ends included)."""
    if n_keys < len(forced):
        raise SettingsError(
            f"{n_keys} keys cannot hold the {len(forced)} forced keys (the first and last frame "
            "included): ask for more keys, or force fewer"
        )


def fill_gaps(keys: ArrayLike, n_keys: int, *, min_spacing: int = 1) -> NDArray[np.int64]:
    """``keys`` (sorted rows, first and last included) grown to ``n_keys`` by splitting the
    longest gap at its middle, ties to the earliest gap, until the count is met. A gap is split
    only when both halves keep ``min_spacing`` frames; when none can be, ``n_keys`` cannot be met
    and a ``SettingsError`` is raised."""
    out = sorted(int(k) for k in np.unique(np.asarray(keys, dtype=np.int64)))
    while len(out) < n_keys:
        gaps = np.diff(out)
        g = int(np.argmax(gaps))
        if gaps[g] < max(2, 2 * min_spacing):
            spaced = f" at least {min_spacing} frames apart" if min_spacing > 1 else ""
            raise SettingsError(
                f"{n_keys} keys{spaced} do not fit in the {out[-1] - out[0] + 1} frames with these forced keys"
            )
        out.insert(g + 1, out[g] + int(gaps[g]) // 2)
    return np.array(out, dtype=np.int64)


def space_keys(keys: ArrayLike, forced: NDArray[np.int64], min_spacing: int) -> NDArray[np.int64]:
    """``keys`` with every key closer than ``min_spacing`` frames to a key kept before it (or to
    the next forced key) dropped, scanning left to right; forced keys always stay (they are
    ``min_spacing`` apart, :func:`keyposes.key_constraints.resolve` checks)."""
    f = [int(v) for v in forced]
    fset = set(f)
    kept: list[int] = []
    nxt = 0
    for k in sorted({int(v) for v in np.asarray(keys, dtype=np.int64)} | fset):
        while nxt < len(f) and f[nxt] < k:
            nxt += 1
        if k in fset:
            kept.append(k)
            continue
        if kept and k - kept[-1] < min_spacing:
            continue
        if nxt < len(f) and f[nxt] - k < min_spacing:
            continue
        kept.append(k)
    return np.array(kept, dtype=np.int64)


def merge_forced(
    keys_of: KeysOfCount, n_keys: int, forced: NDArray[np.int64], *, min_spacing: int = 1
) -> NDArray[np.int64]:
    """Exactly ``n_keys`` keys holding every row of ``forced`` (see the module notes), no two
    closer than ``min_spacing`` frames (:func:`space_keys`, then gaps split as far apart).

    Parameters
    ----------
    keys_of : callable
        ``count -> keys`` of the selector (sorted rows, first and last included).
    n_keys : int
    forced : ndarray of int64
        From :func:`forced_rows` (first and last row included).
    """
    check_count(n_keys, forced)
    best = forced
    # the union grows with the count by at most one key per key asked for, so start where the
    # union cannot yet be too large and go up while it fits
    for count in range(max(2, n_keys - len(forced) + 2), n_keys + 1):
        merged = np.union1d(keys_of(count), forced)
        if min_spacing > 1:
            merged = space_keys(merged, forced, min_spacing)
        if len(merged) > n_keys:
            break
        best = merged
        if len(merged) == n_keys:
            break
    return fill_gaps(best, n_keys, min_spacing=min_spacing)


def sections(forced: NDArray[np.int64]) -> list[tuple[int, int]]:
    """The stretches ``(first, last)`` between consecutive forced rows."""
    f = [int(v) for v in forced]
    return list(zip(f[:-1], f[1:], strict=True))


def fewest_by_sections(
    fewest_in: Callable[[int, int], NDArray[np.int64]], forced: NDArray[np.int64]
) -> NDArray[np.int64]:
    """The union of each section's fewest keys.

    ``fewest_in(a, b)`` gives the fewest keys of the frames ``a .. b`` as rows relative to
    ``a`` (``0`` and ``b - a`` included)."""
    keys: list[int] = [int(forced[0])]
    for a, b in sections(forced):
        if b - a < 2:
            keys.append(b)
            continue
        part = np.asarray(fewest_in(a, b), dtype=np.int64) + a
        keys.extend(int(k) for k in part[1:])
    return np.array(keys, dtype=np.int64)


def combine_counts(costs: Iterable[ArrayLike], n_keys: int, *, summed: bool) -> tuple[list[int], float]:
    """The counts per section that minimise the combined optimum, and that optimum.

    Parameters
    ----------
    costs : iterable of array_like
        Per section, ``c[k]`` its optimum with ``k`` keys (``k >= 2``; entries below 2 and
        ``inf`` mean impossible). A section of 1 or 2 frames has only ``k = 2`` (cost 0).
    n_keys : int
        Keys in all (forced keys shared by two sections counted once).
    summed : bool
        Sum the sections' costs (squared errors) or take their largest (worst errors).

    Returns
    -------
    counts : list of int
        Keys per section, both its ends included.
    value : float
    """
    cs = [np.asarray(c, dtype=np.float64) for c in costs]
    S = len(cs)
    # best[t]: the best value of the first s sections holding t keys counted once (their first
    # key, then every section's keys but its first)
    best = np.full(n_keys + 1, np.inf)
    best[1] = 0.0
    choice = []
    for c in cs:
        new = np.full(n_keys + 1, np.inf)
        arg = np.zeros(n_keys + 1, dtype=np.int64)
        for t in range(1, n_keys + 1):
            if not np.isfinite(best[t]):
                continue
            for k in range(2, min(len(c), n_keys - t + 2)):
                if not np.isfinite(c[k]):
                    continue
                v = best[t] + c[k] if summed else max(best[t], c[k])
                u = t + k - 1
                if v < new[u]:
                    new[u], arg[u] = v, k
        choice.append(arg)
        best = new
    if not np.isfinite(best[n_keys]):
        raise SettingsError(f"{n_keys} keys cannot be spread over the {S} stretches between the forced keys")
    counts = []
    t = n_keys
    for s in range(S - 1, -1, -1):
        k = int(choice[s][t])
        counts.append(k)
        t -= k - 1
    return counts[::-1], float(best[n_keys])


#: ``(first, last, max_keys) -> (costs, keys_of)`` of one section: ``costs[k]`` the optimum with
#: ``k`` keys of the frames ``first .. last`` (``k >= 2``), ``keys_of(k)`` those keys relative to
#: ``first``.
SectionPath = Callable[[int, int, int], tuple[ArrayLike, KeysOfCount]]


def _two_keys(last: int) -> KeysOfCount:
    """``k -> [0, last]``: a section of 1 or 2 frames has only its two ends as keys."""
    return lambda k: np.array([0, last], dtype=np.int64)


def optimum_by_sections(
    path_of: SectionPath, forced: NDArray[np.int64], n_keys: int, *, summed: bool
) -> tuple[NDArray[np.int64], float]:
    """The optimal ``n_keys`` keys holding every forced row, and their value (see the module
    notes): each section's programme for every count it may take, then :func:`combine_counts`."""
    check_count(n_keys, forced)
    parts = sections(forced)
    cap = n_keys - len(parts) + 1  # every other section keeps at least its two ends
    costs: list[NDArray[np.float64]] = []
    keys_of: list[KeysOfCount] = []
    for a, b in parts:
        if b - a < 2:
            costs.append(np.array([np.inf, np.inf, 0.0]))
            keys_of.append(_two_keys(b - a))
            continue
        c, f = path_of(a, b, min(b - a + 1, cap))
        costs.append(np.asarray(c, dtype=np.float64))
        keys_of.append(f)
    counts, value = combine_counts(costs, n_keys, summed=summed)
    keys = {int(forced[0])}
    for (a, _), k, f in zip(parts, counts, keys_of, strict=True):
        keys.update(int(v) + a for v in f(k))
    return np.array(sorted(keys), dtype=np.int64), value


# ---------------------------------------------------------------------------------------
# The door's side: :func:`keyposes.selection.select` hands constrained selections here.


@dataclass(frozen=True, eq=False)
class Rules:
    """What a selection must honour beside its budget (rows of the inputs).

    Attributes
    ----------
    forced : ndarray of int64
        Rows that must be keys (the first and last are added).
    min_spacing : int
        No two keys closer than this many frames.
    frame_budgets : ndarray of shape (n_frames, n_joints) or None
        Per-frame budgets in cm (``inf`` where none applies), with an error budget in cm.
    """

    forced: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    min_spacing: int = 1
    frame_budgets: NDArray[np.float64] | None = None

    def trivial(self, n_frames: int) -> bool:
        inner = np.asarray(self.forced)
        inner = inner[(inner > 0) & (inner < n_frames - 1)]
        return inner.size == 0 and self.min_spacing <= 1 and self.frame_budgets is None


def sliced(x: Any, a: int, b: int) -> Any:
    """The inputs of the frames ``a .. b`` (an :class:`~keyposes.selection.Inputs`)."""

    def cut(v):
        return None if v is None else v[a : b + 1]

    return dataclasses.replace(
        x,
        n_frames=b - a + 1,
        embedding=cut(x.embedding),
        features=cut(x.features),
        positions=cut(x.positions),
        quaternions=cut(x.quaternions),
    )


def _most_keys(forced: NDArray[np.int64], min_spacing: int) -> int:
    """The largest count that fits with the forced keys and the spacing."""
    return 1 + sum((b - a) // min_spacing for a, b in sections(forced))


def select_with(
    entry: Any,
    method: str,
    x: Any,
    budget: Any,
    error: Callable[[NDArray[np.int64]], float] | None,
    rules: Rules,
    options: dict[str, Any],
) -> NDArray[np.int64]:
    """Keys of ``entry`` within ``budget`` that honour ``rules`` (see the module notes): exactly
    through the selector's ``path`` (counts) or ``fewest`` with ``fewest_within`` (error
    budgets) section by section, by merging otherwise."""
    from keyposes.selection.fewest import fewest_keys

    n = x.n_frames
    forced = forced_rows(rules.forced, n)
    m = max(1, int(rules.min_spacing))
    if m > 1 and np.diff(forced).min(initial=n) < m:
        raise SettingsError(f"forced keys closer than the least spacing of {m} frames")
    n_keys = budget.count(n)
    F = rules.frame_budgets
    if F is not None and budget.max_error is None:
        raise SettingsError("per-frame budgets (--foot-drift) go with an error budget in cm (--max-error)")

    def merged(count: int) -> NDArray[np.int64]:
        return merge_forced(
            lambda k: np.asarray(entry.select(x, k, **options), dtype=np.int64), count, forced, min_spacing=m
        )

    if budget.max_error is not None:
        if entry.fewest is not None and entry.fewest_within:

            def fewest_in(a: int, b: int) -> NDArray[np.int64]:
                part = entry.fewest(
                    sliced(x, a, b),
                    budget.max_error,
                    budget.measure,
                    frame_budgets=None if F is None else F[a : b + 1],
                    min_spacing=m,
                    **options,
                )
                if part is None:
                    raise _NotExact
                return np.asarray(part, dtype=np.int64)

            try:
                return fewest_by_sections(fewest_in, forced)
            except _NotExact:
                pass
        if error is None:
            raise SettingsError(f"an error budget for method {method!r} needs the error of a set of keys")
        return fewest_keys(merged, error, budget.max_error, n_min=len(forced), n_max=_most_keys(forced, m))
    if n_keys is None:
        if not entry.own_count:
            raise SettingsError(f"method {method!r} needs a number of keys, a key rate or an error budget")
        own = np.union1d(np.asarray(entry.select(x, None, **options), dtype=np.int64), forced)
        return space_keys(own, forced, m) if m > 1 else own
    check_count(n_keys, forced)
    if entry.path is not None and m == 1:

        def path_of(a: int, b: int, max_keys: int):
            errors, keys_of, _ = entry.path(sliced(x, a, b), max_keys, **options)
            return errors, keys_of

        return _by_sections_kind(path_of, forced, n_keys, entry, x, options)
    return merged(n_keys)


class _NotExact(Exception):
    """A section the selector's exact programme cannot answer: merge instead."""


def _by_sections_kind(path_of, forced, n_keys, entry, x, options) -> NDArray[np.int64]:
    """:func:`optimum_by_sections` with the objective's kind (summed or largest), asked of the
    programme on the shortest section of 3 frames or more (it depends on the options only)."""
    parts = sections(forced)
    a, b = min(parts, key=lambda p: (p[1] - p[0] < 2, p[1] - p[0]))
    summed = bool(entry.path(sliced(x, a, b), 2, **options)[2]) if b - a >= 2 else False
    keys, _ = optimum_by_sections(path_of, forced, n_keys, summed=summed)
    return keys
