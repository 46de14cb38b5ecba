"""Body parts of a skeleton, and per-joint budgets from per-part ones.

Groups are found from joint names under the common conventions (CMU's ``LeftHand`` /
``LeftFoot`` / ``LeftToeBase``, Daz's ``lHand`` / ``lFoot``, 3ds Max's ``LeftAnkle``, Bandai
Namco's ``Hand_L`` / ``Foot_L``, Brekel's and PyMO's Mixamo-like names) together with the tree:

* ``hands``: joints named like a hand or wrist (not a finger);
* ``fingers``: every joint below a hand (CMU's ``LeftFingerBase``, ``LeftHandIndex1``,
  ``LThumb``; Daz's ``lThumb1`` ...);
* ``feet``: joints named like a foot or ankle, and everything below them (toes);
* ``arms``: the chain above each hand up to, not including, the first joint that also leads
  to the head or to the other limbs (clavicle, upper arm, forearm);
* ``legs``: the same above each foot (hip joint, thigh, shin);
* ``spine_head``: every other joint (root, spine, neck, head).

The groups partition the joints. ``end_effectors`` is accepted as a budget name for
``hands``, ``fingers``, ``feet`` and the head (joints named ``head``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from keyposes.motion import Skeleton

__all__ = ["GROUPS", "JointBudget", "budget_weights", "joint_groups"]

GROUPS = ("spine_head", "arms", "hands", "fingers", "legs", "feet")
_FINGER = re.compile(r"finger|thumb|index|middle|ring|pinky|little|carpal|phalanx", re.I)
_HAND = re.compile(r"hand|wrist", re.I)
_FOOT = re.compile(r"foot|ankle", re.I)
_HEAD = re.compile(r"head", re.I)


def _children(parents):
    kids: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def _subtree(kids, j):
    out, stack = [], [j]
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(kids[k])
    return out


def joint_groups(skeleton: Skeleton) -> dict[str, tuple[int, ...]]:
    """The body part of every joint (see the module notes).

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    dict
        ``GROUPS`` names to sorted joint indices; every joint is in exactly one group.
    """
    names = skeleton.names
    parents = np.asarray(skeleton.parents)
    kids = _children(parents)
    group = ["spine_head"] * len(names)
    hands = [j for j, n in enumerate(names) if _HAND.search(n) and not _FINGER.search(n)]
    # a hand below another hand (CMU's LeftHand -> LeftFingerBase is a finger, but a skeleton
    # with Hand -> HandEnd names both): keep the topmost
    hands = [h for h in hands if not any(_is_below(parents, h, o) for o in hands if o != h)]
    feet = [j for j, n in enumerate(names) if _FOOT.search(n)]
    feet = [f for f in feet if not any(_is_below(parents, f, o) for o in feet if o != f)]
    for h in hands:
        for k in _subtree(kids, h):
            group[k] = "fingers"
        group[h] = "hands"
    for f in feet:
        for k in _subtree(kids, f):
            group[k] = "feet"
    limbs = set(hands) | set(feet)
    heads = [j for j, n in enumerate(names) if _HEAD.search(n) and group[j] == "spine_head"]
    for ends, label in ((hands, "arms"), (feet, "legs")):
        for e in ends:
            others = (limbs - {e}) | set(heads)
            k = parents[e]
            # climb while this joint leads to nothing but this limb
            while k >= 0 and not any(_is_below(parents, o, k) for o in others):
                if group[k] == "spine_head":
                    group[k] = label
                k = parents[k]
    return {g: tuple(j for j in range(len(names)) if group[j] == g) for g in GROUPS}


def _is_below(parents, j, anc) -> bool:
    """Whether joint ``j`` is a proper descendant of ``anc``."""
    k = parents[j]
    while k >= 0:
        if k == anc:
            return True
        k = parents[k]
    return False


@dataclass(frozen=True, eq=False)
class JointBudget:
    """Per-joint budgets and the weights that turn them into one budget.

    Attributes
    ----------
    max_error : float
        The budget the weights refer to (cm): joint ``k`` is within its budget exactly when
        ``weights[k] * e_k <= max_error``.
    budgets : ndarray of shape (n_joints,)
        Each joint's budget in cm (``inf``: the joint does not count).
    weights : ndarray of shape (n_joints,)
        ``max_error / budgets`` (0 for joints that do not count).
    counted_joints : tuple of str
    groups : dict
        The groups used (``joint_groups``), by name.
    """

    max_error: float
    budgets: np.ndarray
    weights: np.ndarray
    counted_joints: tuple[str, ...]
    groups: dict[str, tuple[int, ...]]

    def record(self, names: tuple[str, ...]) -> dict:
        """What a JSON result says about the joints: budget per counted joint, names left out."""
        return {
            "max_error_cm": self.max_error,
            "joint_budgets_cm": {names[k]: float(b) for k, b in enumerate(self.budgets) if math.isfinite(b)},
            "joints_left_out": [names[k] for k, b in enumerate(self.budgets) if not math.isfinite(b)],
        }


def _budget_value(name, value):
    if value is None:
        return math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"budget for {name!r} must be a number of cm or None, got {value!r}")
    if not value > 0:
        raise ValueError(f"budget for {name!r} must be > 0 cm (None leaves the joints out), got {value!r}")
    return float(value)


def budget_weights(
    skeleton: Skeleton,
    max_error: float,
    *,
    groups: Mapping[str, float | None] | None = None,
    joints: Mapping[str, float | None] | None = None,
    exclude=(),
) -> JointBudget:
    """Per-joint budgets from a default, per-group and per-joint budgets.

    Parameters
    ----------
    skeleton : Skeleton
    max_error : float
        The default budget in cm, for every joint not named otherwise.
    groups : mapping, optional
        Group name (``GROUPS`` or ``"end_effectors"``) to a budget in cm, or ``None`` to leave
        the group out. E.g. ``{"end_effectors": 3, "fingers": None}``.
    joints : mapping, optional
        Joint name to a budget in cm or ``None``; overrides the groups.
    exclude : iterable of str
        Group or joint names to leave out (the same as mapping them to ``None``).

    Returns
    -------
    JointBudget
    """
    default = _budget_value("max_error", max_error)
    if not math.isfinite(default):
        raise ValueError("max_error must be a number of cm")
    part = joint_groups(skeleton)
    names = skeleton.names
    index = {n: j for j, n in enumerate(names)}
    heads = tuple(j for j in part["spine_head"] if _HEAD.search(names[j]))
    named = dict(part)
    named["end_effectors"] = tuple(sorted(part["hands"] + part["fingers"] + part["feet"] + heads))
    budgets = np.full(len(names), default)
    spec = dict(groups or {})
    per_joint = dict(joints or {})
    for x in exclude:
        (per_joint if x in index and x not in named else spec)[x] = None
    # end_effectors first, so that a named group (e.g. fingers: None) wins over it
    for g in sorted(spec, key=lambda g: g != "end_effectors"):
        if g not in named:
            raise ValueError(f"unknown joint group {g!r}; choose from {', '.join(list(GROUPS) + ['end_effectors'])}")
        budgets[list(named[g])] = _budget_value(g, spec[g])
    for n, v in per_joint.items():
        if n not in index:
            raise ValueError(f"unknown joint {n!r} in the joint budgets")
        budgets[index[n]] = _budget_value(n, v)
    if not np.any(np.isfinite(budgets)):
        raise ValueError("every joint is left out: nothing to keep within budget")
    weights = np.where(np.isfinite(budgets), default / budgets, 0.0)
    counted = tuple(n for n, b in zip(names, budgets, strict=True) if math.isfinite(b))
    return JointBudget(default, budgets, weights, counted, part)
