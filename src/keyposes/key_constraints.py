"""What an animator asks of the keys besides a budget: keys that must be there (locked frames,
contact onsets and releases, jump apexes, the ends of holds), a least spacing, and a tighter
budget on planted feet (``foot_drift``). One frozen value, :class:`KeyConstraints`, part of
:class:`keyposes.settings.Settings`; resolved against a clip by :func:`resolve`.

Frames given here are **file frames** (the numbering every output uses); :func:`resolve` turns
them into clip rows and refuses one outside the frames used.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from keyposes import contacts as _contacts
from keyposes.budget import FrameBudget
from keyposes.clip import Clip
from keyposes.errors import FormatError, SettingsError

__all__ = ["FrameBudget", "KeyConstraints", "Resolved", "keys_from_record", "parse_frames", "resolve", "resolve_found"]


def _flag(name: str) -> str:
    """``"min_spacing (--min-spacing)"``: the setting and its command-line option."""
    return f"{name} (--{name.replace('_', '-')})"


def _whole(name: str, v: Any, low: int) -> None:
    if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < low):
        raise SettingsError(f"{_flag(name)} must be a whole number >= {low}, got {v!r}")


def _positive(name: str, v: Any) -> None:
    if v is not None and (
        isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(float(v)) and float(v) > 0)
    ):
        raise SettingsError(f"{_flag(name)} must be a number > 0, got {v!r}")


@dataclass(frozen=True)
class KeyConstraints:
    """Keys the selection must hold, and limits beside the budget.

    Attributes
    ----------
    force_keys : tuple of int
        File frames that must be keys (``--force-keys 0,120,240``, ``--force-keys-from``).
    contact_keys : bool
        A key at every contact onset and release of every foot joint (``--contact-keys``).
    apex_keys : bool
        A key at every jump apex (``--apex-keys``).
    hold_keys : bool
        Both ends of every hold, so that a still span stays still (``--hold-keys``).
    min_spacing : int or None
        No two keys closer than this many frames (``--min-spacing``); forced keys closer than
        it are refused.
    foot_drift : float or None
        cm: on every frame of a contact span, that foot joint within this of the original
        (``--foot-drift``), as per-frame budgets (:class:`FrameBudget`) beside the budget.
    floor_height, contact_height, contact_speed, min_contact, hold_frames
        Contact detection (:func:`keyposes.contacts.detect_contacts`): floor (cm, None:
        estimated), height (cm), speed (m/s), shortest span (frames), shortest hold (frames).
    """

    force_keys: tuple[int, ...] = ()
    contact_keys: bool = False
    apex_keys: bool = False
    hold_keys: bool = False
    min_spacing: int | None = None
    foot_drift: float | None = None
    floor_height: float | None = None
    contact_height: float = _contacts.DEFAULT_HEIGHT_CM
    contact_speed: float = _contacts.DEFAULT_SPEED_M_S
    min_contact: int = _contacts.DEFAULT_MIN_SPAN
    hold_frames: int = _contacts.DEFAULT_HOLD_FRAMES

    def __post_init__(self) -> None:
        try:
            keys = tuple(self.force_keys)
        except TypeError:
            raise SettingsError(f"force_keys must be a list of file frames, got {self.force_keys!r}") from None
        for k in keys:
            if isinstance(k, bool) or not isinstance(k, numbers.Integral) or k < 0:
                raise SettingsError(f"a forced key must be a file frame number (0 or more), got {k!r}")
        object.__setattr__(self, "force_keys", tuple(sorted({int(k) for k in keys})))
        for name in ("contact_keys", "apex_keys", "hold_keys"):
            if not isinstance(getattr(self, name), bool):
                raise SettingsError(f"{_flag(name)} must be true or false, got {getattr(self, name)!r}")
        _whole("min_spacing", self.min_spacing, 1)
        _whole("min_contact", self.min_contact, 1)
        _whole("hold_frames", self.hold_frames, 2)
        for name in ("foot_drift", "contact_height", "contact_speed"):
            _positive(name, getattr(self, name))
        if self.floor_height is not None and (
            isinstance(self.floor_height, bool)
            or not isinstance(self.floor_height, numbers.Real)
            or not math.isfinite(self.floor_height)
        ):
            raise SettingsError(f"{_flag('floor_height')} must be a number of cm, got {self.floor_height!r}")

    @property
    def needs_contacts(self) -> bool:
        return self.contact_keys or self.apex_keys or self.hold_keys or self.foot_drift is not None

    @property
    def is_default(self) -> bool:
        return self == KeyConstraints()

    def contact_options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`keyposes.contacts.detect_contacts`."""
        return {
            "height_cm": self.contact_height,
            "speed_m_s": self.contact_speed,
            "min_span": self.min_contact,
            "floor_cm": self.floor_height,
            "hold_frames": self.hold_frames,
        }

    def to_dict(self) -> dict[str, Any]:
        """The settings that differ from the defaults (JSON-ready)."""
        default = KeyConstraints()
        return {
            f.name: (list(v) if isinstance(v, tuple) else v)
            for f in dataclasses.fields(self)
            if (v := getattr(self, f.name)) != getattr(default, f.name)
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> KeyConstraints:
        names = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - names)
        if bad:
            raise SettingsError(f"unknown key constraint(s) {', '.join(bad)}; known: {', '.join(sorted(names))}")
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**values)


@dataclass(frozen=True, eq=False)
class Resolved:
    """:class:`KeyConstraints` on one clip (rows of the clip).

    Attributes
    ----------
    forced : ndarray of int64
        Sorted unique rows that must be keys, the first and last row included.
    min_spacing : int or None
    frame_budgets : list of (ndarray of int64, int, int, float)
        (joint indices, first row, last row, cm) per budget.
    contacts : Contacts
    """

    forced: NDArray[np.int64]
    min_spacing: int | None
    frame_budgets: list[tuple[NDArray[np.int64], int, int, float]]
    contacts: _contacts.Contacts

    @property
    def n_forced(self) -> int:
        return int(self.forced.shape[0])

    def frame_matrix(self, n_joints: int) -> NDArray[np.float64] | None:
        """The frame budgets in cm, shape (n_frames, n_joints), ``inf`` where none applies;
        None without frame budgets."""
        if not self.frame_budgets:
            return None
        n = self.contacts.in_contact.shape[0]
        B = np.full((n, n_joints), np.inf)
        for joints, a, b, cm in self.frame_budgets:
            B[a : b + 1, joints] = np.minimum(B[a : b + 1, joints], cm)
        return B

    def budget_matrix(self, n_joints: int, max_error: float) -> NDArray[np.float64] | None:
        """Per frame and joint budgets in cm, shape (n_frames, n_joints): ``max_error``
        everywhere, lowered where a frame budget says so; None without frame budgets."""
        F = self.frame_matrix(n_joints)
        return None if F is None else np.minimum(F, float(max_error))


def resolve(
    constraints: KeyConstraints,
    clip: Clip,
    *,
    frame_budgets: Sequence[FrameBudget] = (),
    contacts: _contacts.Contacts | None = None,
) -> Resolved:
    """The rows the constraints force on ``clip``, its per-frame budgets, and its contacts
    (:func:`resolve_found` with the clip's contacts, found here unless given)."""
    found = contacts if contacts is not None else _contacts.clip_contacts(clip, **constraints.contact_options())
    return resolve_found(
        constraints,
        found,
        n_frames=clip.n_frames,
        start=clip.start,
        joint_names=clip.joint_names,
        frame_budgets=frame_budgets,
    )


def resolve_found(
    constraints: KeyConstraints,
    found: _contacts.Contacts,
    *,
    n_frames: int,
    start: int,
    joint_names: Sequence[str],
    frame_budgets: Sequence[FrameBudget] = (),
    numbering: str = "file frames",
) -> Resolved:
    """:func:`resolve` on any frames: ``n_frames`` rows numbered from ``start`` (the file's
    numbering; the Blender add-on passes scene frames and ``numbering="frames"``), the contacts
    already found on them.

    Raises ``SettingsError`` for a forced key or a frame budget outside the frames used, an
    unknown joint, or forced keys closer than ``min_spacing``."""
    c = constraints
    n = int(n_frames)
    first, last = start, start + n - 1
    rows: set[int] = {0, n - 1}
    for k in c.force_keys:
        if not first <= k <= last:
            raise SettingsError(f"forced key {k} is outside the {numbering} used ({first}-{last})")
        rows.add(k - start)
    if c.contact_keys:
        rows.update(int(r) for r in found.events())
    if c.apex_keys:
        rows.update(int(r) for r in found.apexes)
    if c.hold_keys:
        rows.update(int(r) for span in found.holds for r in span)
    forced = np.array(sorted(rows), dtype=np.int64)
    if c.min_spacing is not None and forced.size > 1:
        gaps = np.diff(forced)
        g = int(np.argmin(gaps))
        if gaps[g] < c.min_spacing:
            raise SettingsError(
                f"the forced keys {forced[g] + start} and {forced[g + 1] + start} are "
                f"closer than --min-spacing {c.min_spacing} frames"
            )
    budgets: list[tuple[NDArray[np.int64], int, int, float]] = []
    index = {name: j for j, name in enumerate(joint_names)}
    for fb in frame_budgets:
        if fb.first < first or fb.last > last:
            raise SettingsError(
                f"a frame budget on frames {fb.first}-{fb.last} is outside the {numbering} used ({first}-{last})"
            )
        unknown = [j for j in fb.joints if j not in index]
        if unknown:
            raise SettingsError(f"a frame budget names joint(s) the clip does not have: {', '.join(unknown)}")
        budgets.append(
            (np.array([index[j] for j in fb.joints], dtype=np.int64), fb.first - start, fb.last - start, fb.cm)
        )
    if c.foot_drift is not None:
        for i, j in enumerate(found.joints):
            for a, b in _contacts.runs(found.in_contact[:, i]):
                budgets.append((np.array([j], dtype=np.int64), a, b, float(c.foot_drift)))
    return Resolved(forced, c.min_spacing, budgets, found)


def parse_frames(text: str, option: str = "--force-keys") -> tuple[int, ...]:
    """``"0,120,240"`` as file frames, or a one-line ``SettingsError``."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            v = int(part)
        except ValueError:
            raise SettingsError(f"{option} takes file frame numbers separated by commas, got {part!r}") from None
        if v < 0:
            raise SettingsError(f"{option} takes file frame numbers (0 or more), got {v}")
        out.append(v)
    if not out:
        raise SettingsError(f"{option} needs at least one file frame number")
    return tuple(out)


def keys_from_record(path: str | os.PathLike[str]) -> tuple[int, ...]:
    """The keys (file numbering) of a ``.keys.json`` record (``--force-keys-from``).

    Raises ``FormatError`` naming the file (and the line and column of a JSON syntax error),
    ``OSError`` when it cannot be read."""
    name = os.fspath(path)
    with open(path, encoding="utf-8") as f:
        text = f.read()
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"column {exc.colno}: not JSON ({exc.msg})", path=name, line=exc.lineno) from None
    keys = d.get("keys") if isinstance(d, dict) else None
    if not isinstance(keys, list) or not all(isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in keys):
        raise FormatError('not a keyposes record (no "keys" list of file frames)', path=name)
    return tuple(keys)
