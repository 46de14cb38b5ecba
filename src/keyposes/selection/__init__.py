"""Key-frame selection: one registry, one front door.

:data:`SELECTORS` maps a method name to its :class:`Selector` (the function, what it needs,
what it can do beyond one count). :func:`select` is the only way in: it turns a
:class:`Budget` into a count, asks the selector for its capabilities (an exact error budget,
its own count) by attribute, and checks what comes back. Keys are sorted, unique int64 rows
of the inputs, the first and last row included.

Adding a selector: one module in this package with a ``SELECTOR = Selector(...)`` entry, and
one line in :data:`SELECTORS`. The registry is a plain dict: importing this package
registers nothing anywhere else, and nothing finds a selector by its module. A selector
registered at run time (a plugin) reaches a batch worker through :func:`using`, which answers
for it in that task only and leaves the registry of the worker as it was.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from keyposes.budget import Budget, check_n_keys, n_keys_for_rate
from keyposes.clip import NO_POSITIONS, Clip
from keyposes.errors import SettingsError
from keyposes.options import check
from keyposes.selection import curves, greedy, optimal, quaternion, saliency, uniform
from keyposes.selection._protocol import INPUTS, Inputs, Selector
from keyposes.selection.fewest import fewest_keys
from keyposes.selection.forced import Rules, select_with

__all__ = [
    "INPUTS",
    "SELECTORS",
    "Rules",
    "Budget",
    "Inputs",
    "Selector",
    "check_n_keys",
    "check_options",
    "inputs_for",
    "method_key",
    "n_keys_for_rate",
    "select",
    "selector",
    "using",
]

#: The selectors, by name; the order is the order of comparisons and figures.
SELECTORS: dict[str, Selector] = {
    "curves": curves.SELECTOR,
    "uniform": uniform.SELECTOR,
    "saliency": saliency.SELECTOR,
    "quaternion": quaternion.SELECTOR,
    "greedy": greedy.SELECTOR,
    "optimal": optimal.SELECTOR,
}


#: Entries that answer for their names before :data:`SELECTORS`, in this context only (:func:`using`).
_USING: ContextVar[Mapping[str, Selector]] = ContextVar("keyposes_selectors_using", default=MappingProxyType({}))


@contextmanager
def using(entries: Mapping[str, Selector]) -> Iterator[None]:
    """While the block runs, ``entries`` answer for their names (before :data:`SELECTORS`), in
    this thread or task only; the registry itself is never changed.

    A batch worker runs a selector its parent registered at run time this way.

    Examples
    --------
    >>> toy = Selector(lambda x, n, /: uniform.uniform_keys(x.n_frames, n))
    >>> with using({"toy": toy}):
    ...     selector("toy") is toy
    True
    >>> "toy" in SELECTORS
    False
    """
    token = _USING.set(MappingProxyType({**_USING.get(), **entries}))
    try:
        yield
    finally:
        _USING.reset(token)


def selector(method: str) -> Selector:
    """The registry entry of ``method``, or a ``SettingsError`` listing the choices."""
    entry = _USING.get().get(method)
    if entry is not None:
        return entry
    try:
        return SELECTORS[method]
    except KeyError:
        raise SettingsError(f"unknown method {method!r}; choose one of {', '.join(SELECTORS)}") from None


def method_key(method: str, embedding: str | None = None) -> str:
    """The name of a result: ``"curves:tsne"`` for a method that embeds, else the method.

    Examples
    --------
    >>> method_key("curves", "pca"), method_key("optimal", "pca")
    ('curves:pca', 'optimal')
    """
    return f"{method}:{embedding}" if "embedding" in selector(method).needs and embedding else method


def check_options(method: str, options: Mapping[str, Any]) -> None:
    """Refuse options ``method`` does not take, or values it cannot use (``SettingsError``): each
    value against the selector's table (:func:`keyposes.options.check`), then the rules that tie
    values together (``Selector.check_options``)."""
    entry = selector(method)
    unknown = sorted(k for k in options if k not in entry.option_names)
    if unknown:
        owners = sorted({m for m, e in SELECTORS.items() for k in unknown if k in e.option_names})
        where = f" (it belongs to {', '.join(owners)})" if owners else ""
        raise SettingsError(f"method {method!r} takes no option {', '.join(unknown)}{where}")
    check(entry.options, options, owner=f"method {method!r}")
    if entry.check_options is not None:
        entry.check_options(options)


def inputs_for(
    clip: Clip,
    method: str,
    *,
    features: str = "channels",
    embedding: NDArray[np.float64] | None = None,
    played: str = "slerp",
) -> Inputs:
    """The :class:`Inputs` ``method`` needs, from the arrays of ``clip``.

    Parameters
    ----------
    clip : Clip
    method : str
        A key of :data:`SELECTORS`.
    features : str
        Which :meth:`Clip.feature_matrix` a selector that needs ``"features"`` gets.
    embedding : ndarray of shape (clip.n_frames, n_components), optional
        Required when the method needs an embedding (see :func:`keyposes.embedding.embed`).
    played : str
        :attr:`Inputs.played`: the rebuild, or ``"cubic"``.

    Examples
    --------
    >>> import keyposes as kp
    >>> clip = kp.make_clip(kp.read(kp.sample_path()))
    >>> x = kp.inputs_for(clip, "greedy", features="positions")
    >>> x.features.shape, x.embedding is None
    ((343, 93), True)
    >>> kp.select(x, "greedy", kp.Budget(n_keys=5)).tolist()[::4]
    [0, 342]
    """
    entry = selector(method)
    needs = entry.needs
    wanted = set(needs) | set(entry.uses)
    if "embedding" in needs and embedding is None:
        raise SettingsError(f"method {method!r} needs an embedding of the frames")
    if "quaternions" in needs and clip.quaternions is None:
        raise SettingsError(f"method {method!r} needs joint rotations, and marker data has none")
    if "positions" in needs and "quaternions" not in needs and not clip.positions_known:
        # (a selector that needs the rotations takes only the root's path from the positions,
        # which such a clip has: the quaternion distance)
        raise SettingsError(f"method {method!r} needs joint positions; {NO_POSITIONS}")
    return Inputs(
        n_frames=clip.n_frames,
        fps=clip.fps,
        skeleton=clip.skeleton,
        embedding=embedding if "embedding" in wanted else None,
        features=clip.feature_matrix(features) if "features" in wanted else None,
        positions=clip.positions if "positions" in wanted else None,
        quaternions=clip.quaternions if "quaternions" in wanted else None,
        played=played,
    )


def select(
    x: Inputs,
    method: str = "curves",
    budget: Budget | None = None,
    *,
    error: Callable[[NDArray[np.int64]], float] | None = None,
    rules: Rules | None = None,
    **options: Any,
) -> NDArray[np.int64]:
    """Key frames by ``method`` within ``budget``: the one door into every selector.

    Parameters
    ----------
    x : Inputs
        What the method needs (:func:`inputs_for` builds it from a clip).
    method : str
        A key of :data:`SELECTORS`.
    budget : Budget, optional
        A count, a rate, or an error limit; none of them (the default) lets a selector with
        ``own_count`` choose its count.
    error : callable, optional
        ``keys -> error`` in the unit of ``budget.max_error``, for an error budget the
        selector cannot meet exactly itself (the count is then searched for).
    rules : Rules, optional
        Forced keys, a least spacing and per-frame budgets every selector honours
        (:mod:`keyposes.selection.forced`): exactly where the selector has a ``path`` (counts)
        or a ``fewest`` with ``fewest_within`` (error budgets), by merging otherwise.
    **options
        The selector's options (:attr:`Selector.options`).

    Returns
    -------
    keys : ndarray of shape (n_keys,), int64
        Sorted unique rows of ``x``, the first and last included.

    Examples
    --------
    >>> import numpy as np
    >>> x = Inputs(n_frames=5, fps=30.0, features=np.array([[0.0], [1.0], [4.0], [1.0], [0.0]]))
    >>> select(x, "optimal", Budget(n_keys=3)).tolist()
    [0, 2, 4]
    """
    entry = selector(method)
    budget = Budget() if budget is None else budget
    check_options(method, options)
    missing = [n for n in entry.needs if getattr(x, n) is None]
    if missing:
        raise SettingsError(f"method {method!r} needs {', '.join(missing)}, which the inputs do not have")
    n_keys = budget.count(x.n_frames)
    keys: Any
    if rules is not None and not rules.trivial(x.n_frames):
        keys = np.asarray(select_with(entry, method, x, budget, error, rules, dict(options)), dtype=np.int64)
        if n_keys is not None and keys.shape != (n_keys,):
            raise RuntimeError(f"selector {method!r} with forced keys returned {keys.shape[0]} keys, not {n_keys}")
        return keys
    if budget.max_error is not None:
        keys = None
        if entry.fewest is not None:
            keys = entry.fewest(x, budget.max_error, budget.measure, **options)
        if keys is None:
            if error is None:
                raise SettingsError(f"an error budget for method {method!r} needs the error of a set of keys")
            if x.n_frames < 2:
                check_n_keys(2, x.n_frames)
            keys = fewest_keys(lambda n: entry.select(x, n, **options), error, budget.max_error, n_max=x.n_frames)
    elif n_keys is None:
        if not entry.own_count:
            raise SettingsError(f"method {method!r} needs a number of keys, a key rate or an error budget")
        keys = entry.select(x, None, **options)
    else:
        keys = entry.select(x, n_keys, **options)
    keys = np.asarray(keys, dtype=np.int64)
    if n_keys is not None and keys.shape != (n_keys,):
        raise RuntimeError(f"selector {method!r} returned {keys.shape[0]} keys, not {n_keys}")
    return keys
