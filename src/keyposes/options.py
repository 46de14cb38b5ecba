"""Options declared as tables (the scikit-learn lesson): each selector and each embedding lists
its options as :class:`Option` rows (name, type, range or choices, default, unit, help, CLI
flag), and one function, :func:`check`, validates values against them.

The same rows build the command line's option groups and ``--help`` (:mod:`keyposes.cli._options`)
and the option tables of ``docs/options.md`` (:func:`markdown`; a test fails when the page and
the tables disagree). Adding an option to a selector or an embedding is one row here and nothing
in ``cli/`` or ``settings.py``. Rules that tie two options together (``max_iter`` at least
``early_exaggeration_iter``) stay in the owner's ``check`` function.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from keyposes.errors import SettingsError

__all__ = ["KINDS", "Option", "check", "check_value", "markdown", "table"]

#: What an option holds: a number, a whole number, true/false, one of ``choices``, a list of
#: them, a text, or anything (checked by its owner only).
KINDS = ("float", "int", "bool", "choice", "list", "str", "any")
_CLOSED = ("both", "left", "right", "neither")


@dataclass(frozen=True)
class Option:
    """One option of a selector or an embedding.

    Attributes
    ----------
    name : str
        The key in ``Settings.selector_options`` / ``embedding_options``.
    kind : str
        One of :data:`KINDS`.
    default : object
        The value used when the option is not given (recorded beside results for embeddings).
    help : str
        One line for ``--help`` and the docs.
    unit : str
        ``"s"``, ``"frames"``, ``"cm"``, ... (empty for none).
    low, high : float, optional
        The range of a number; ``closed`` says which ends belong to it.
    closed : {"both", "left", "right", "neither"}
    choices : tuple
        The values of a ``choice`` or ``list``; for a number, words also allowed (``"auto"``).
    none : bool
        ``None`` is allowed (it means "not set", e.g. no limit).
    what : str
        A few words said in parentheses after the name in a refusal: "theta (Barnes-Hut accuracy)".
    rule : str
        The rule a refusal states, when the one made from the range is not what to say.
    strict : bool
        A number option that refuses ``True``/``False``.
    refuse : tuple
        Values refused even in range (e.g. 0 threads), said with ``rule``.
    flag : str, optional
        Its command-line flag (``"--min-gap"``); ``None``: library only.
    metavar : str, optional
        The placeholder in ``--help``.
    cli_kind : str, optional
        The kind of the flag's value when it is not the option's (``"float"`` for a cm figure
        that becomes a per-group mapping).
    from_cli : callable, optional
        The option's value from the flag's value (e.g. that cm figure into the mapping).
    flag_help : str
        What ``--help`` says of the flag, when it is not :attr:`help`.
    """

    name: str
    kind: str = "any"
    default: Any = None
    help: str = ""
    unit: str = ""
    low: float | None = None
    high: float | None = None
    closed: str = "both"
    choices: tuple[Any, ...] = ()
    none: bool = False
    what: str = ""
    rule: str = ""
    strict: bool = False
    refuse: tuple[Any, ...] = ()
    flag: str | None = None
    metavar: str | None = None
    cli_kind: str | None = None
    from_cli: Callable[[Any], Any] | None = None
    flag_help: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"option {self.name}: unknown kind {self.kind!r}; choose from {', '.join(KINDS)}")
        if self.closed not in _CLOSED:
            raise ValueError(f"option {self.name}: closed must be one of {', '.join(_CLOSED)}")
        if self.flag is not None and not self.flag.startswith("--"):
            raise ValueError(f"option {self.name}: a flag starts with --, got {self.flag!r}")

    def range_text(self) -> str:
        """The rule of its range in words: ``"positive"``, ``"0 or more"``, ``"in [0, 1)"``."""
        lo, hi = self.low, self.high
        left = self.closed in ("both", "left")
        right = self.closed in ("both", "right")
        if lo is not None and hi is None:
            if left:
                return "0 or more" if lo == 0 else f"at least {lo:g}"
            return "positive" if lo == 0 else f"above {lo:g}"
        if hi is not None and lo is None:
            return f"at most {hi:g}" if right else f"below {hi:g}"
        if lo is not None and hi is not None:
            return f"in {'[' if left else '('}{lo:g}, {hi:g}{']' if right else ')'}"
        return ""

    def describe(self) -> str:
        """Type, range or choices, unit and default in a few words (for ``--help`` and docs)."""
        if self.kind in ("choice", "list"):
            what = ("one of " if self.kind == "choice" else "comma-separated: ") + ", ".join(map(str, self.choices))
        else:
            what = {"float": "number", "int": "whole number", "bool": "true or false", "str": "text", "any": "value"}[
                self.kind
            ]
            rng = self.range_text()
            if rng:
                what += f", {rng}"
            if self.choices:
                what += " or " + " or ".join(map(repr, self.choices))
        if self.unit:
            what += f" ({self.unit})"
        return what


def table(rows: Iterable[Option | str]) -> tuple[Option, ...]:
    """Rows as options (a bare name is an undeclared option: any value, no flag), names unique."""
    out = tuple(r if isinstance(r, Option) else Option(r) for r in rows)
    names = [o.name for o in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"option(s) {', '.join(twice)} declared twice")
    return out


def _label(o: Option) -> str:
    return f"{o.name} ({o.what})" if o.what else o.name


def _refused(o: Option, value: Any) -> SettingsError:
    rule = o.rule or o.range_text()
    verb = "must" if rule.startswith("not ") else "must be"
    return SettingsError(f"{_label(o)} {verb} {rule}, got {value!r}")


def _in_range(o: Option, x: float) -> bool:
    if not math.isfinite(x):
        return False
    left = o.closed in ("both", "left")
    right = o.closed in ("both", "right")
    if o.low is not None and not (x >= o.low if left else x > o.low):
        return False
    return not (o.high is not None and not (x <= o.high if right else x < o.high))


def check_value(o: Option, value: Any) -> None:
    """Refuse ``value`` for ``o`` with a one-line ``SettingsError`` naming the option and the rule."""
    if value is None and o.none:
        return
    if o.kind in ("float", "int"):
        if o.choices and isinstance(value, str):
            if value in o.choices:
                return
            raise _refused(o, value)
        if o.strict and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
            raise _refused(o, value)
        try:
            x = float(value)
        except (TypeError, ValueError):
            if o.choices or o.strict:
                raise _refused(o, value) from None
            raise SettingsError(f"{o.name} must be a number, got {value!r}") from None
        if o.kind == "int" and (not math.isfinite(x) or x != int(x)):
            if o.strict:
                raise _refused(o, value)
            raise SettingsError(f"{o.name} must be a whole number, got {value!r}")
        if not _in_range(o, x) or value in o.refuse:
            raise _refused(o, value)
    elif o.kind == "bool":
        if not isinstance(value, bool):
            raise SettingsError(f"{o.name} must be true or false, got {value!r}")
    elif o.kind == "choice":
        if value not in o.choices:
            raise SettingsError(f"unknown {o.name} {value!r}; choose one of {', '.join(map(str, o.choices))}")
    elif o.kind == "list":
        items = (value,) if isinstance(value, str) else tuple(value) if isinstance(value, Iterable) else None
        if items is None:
            raise SettingsError(f"{o.name} must be a list of: {', '.join(map(str, o.choices))}, got {value!r}")
        bad = [v for v in items if v not in o.choices]
        if bad:
            raise SettingsError(
                f"unknown {o.what or o.name} {', '.join(map(repr, bad))}; choose from {', '.join(map(str, o.choices))}"
            )
        if not items:
            raise SettingsError(f"{o.name} needs at least one of: {', '.join(map(str, o.choices))}")
    elif o.kind == "str" and not isinstance(value, str):
        raise SettingsError(f"{o.name} must be text, got {value!r}")


def check(rows: Sequence[Option], values: Mapping[str, Any], *, owner: str) -> None:
    """Refuse an option ``rows`` does not declare, or a value one cannot take (``SettingsError``).

    Parameters
    ----------
    rows : sequence of Option
        The table of a selector or an embedding.
    values : mapping
        The options given.
    owner : str
        Who the table belongs to, for the message: ``"method 'curves'"``.

    Examples
    --------
    >>> rows = table([Option("gap", "float", 0.15, low=0, unit="s")])
    >>> check(rows, {"gap": 0.2}, owner="method 'toy'")
    >>> check(rows, {"gap": -1}, owner="method 'toy'")
    Traceback (most recent call last):
    ...
    keyposes.errors.SettingsError: gap must be 0 or more, got -1
    """
    known = {o.name: o for o in rows}
    unknown = sorted(k for k in values if k not in known)
    if unknown:
        raise SettingsError(f"{owner} takes no option {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    for name, value in values.items():
        check_value(known[name], value)


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown(owners: Mapping[str, Sequence[Option]], *, title: str) -> str:
    """The options of every owner as Markdown tables (what ``docs/options.md`` holds)."""
    out = [f"## {title}", ""]
    for owner, rows in owners.items():
        out += [f"### `{owner}`", ""]
        if not rows:
            out += ["No options.", ""]
            continue
        out += ["| option | flag | type | default | what |", "|---|---|---|---|---|"]
        for o in rows:
            default = "none" if o.default is None else f"`{o.default!r}`"
            out.append(
                f"| `{o.name}` | {f'`{o.flag}`' if o.flag else ''} | {_cell(o.describe())} | {_cell(default)} "
                f"| {_cell(o.help)} |"
            )
        out.append("")
    return "\n".join(out)
