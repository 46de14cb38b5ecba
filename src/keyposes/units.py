"""Length units of motion files, and detecting them from a skeleton's size.

BVH files do not state their length unit. A skeleton is a human, and a standing adult is
150 to 200 cm tall, so the size of the rest pose (offsets accumulated from the root,
no rotations needed) tells the unit.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["UNITS", "TYPICAL_HEIGHT_CM", "rest_extent", "detect_length_unit", "resolve_length_unit"]

#: Centimetres per unit. ``"cmu"`` is the CMU database's own unit: its ASF files scale
#: lengths by 0.45 to inches (``length 0.45``), so one unit is 1/0.45 inch (5.644 cm).
UNITS: dict[str, float] = {
    "mm": 0.1,
    "cm": 1.0,
    "in": 2.54,
    "cmu": 2.54 / 0.45,
    "m": 100.0,
}

#: The height detection aims at, in centimetres: the middle of the 150 to 200 cm adult range.
TYPICAL_HEIGHT_CM = 170.0


def rest_extent(skeleton) -> float:
    """Size of the rest pose, in file units.

    Parameters
    ----------
    skeleton : Skeleton
        ``offsets`` of shape (n_joints, 3), file units.

    Returns
    -------
    float
        The largest extent (max - min) along x, y or z of all joints and End Sites with
        offsets accumulated along the parents. The largest axis is used so that Y-up and
        Z-up files, and skeletons whose rest pose lies along another axis (the Bandai
        files' local frames point the spine along x), all give their height; in a T-pose
        the arm span, about equal to the height, may win instead, which is as good.
    """
    from keyposes.kinematics import rest_positions

    pos = rest_positions(skeleton)
    points = [pos] + [(pos[p] + np.asarray(o, dtype=np.float64))[None] for p, o in skeleton.end_sites]
    points = np.concatenate(points, axis=0)
    if points.size == 0 or not np.isfinite(points).all():
        return float("nan")
    return float((points.max(axis=0) - points.min(axis=0)).max())


def detect_length_unit(skeleton) -> tuple[str, float]:
    """Guess the length unit of a skeleton from its rest-pose size.

    The unit chosen is the one from :data:`UNITS` that makes the rest-pose extent
    (:func:`rest_extent`) closest to :data:`TYPICAL_HEIGHT_CM` (170 cm) on a log scale.
    The thresholds this implies lie at the geometric means between neighbouring units,
    e.g. extent ``h`` (file units)::

        h >= 537.6   -> "mm"   (170 cm / sqrt(0.1 * 1))
        106.7 .. 537.6 -> "cm"   (170 / sqrt(1 * 2.54))
        44.9 .. 106.7  -> "in"   (170 / sqrt(2.54 * 5.644))
        7.16 .. 44.9   -> "cmu"  (170 / sqrt(5.644 * 100))
        h < 7.16       -> "m"

    so a skeleton is read as centimetres if it measures 107 to 538 units, i.e. anything
    from a child to a giant, and as CMU units from 7 to 45 (CMU skeletons measure about
    25 to 30). The bands are wide because a rest pose is not a standing height: a T-pose
    measures the arm span, an A-pose less than the height.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    name : str
        A key of :data:`UNITS`, or ``"unknown"`` only for a degenerate skeleton (all
        offsets zero, or non-finite).
    cm_per_unit : float
        Centimetres per file unit (1.0 for ``"unknown"``).
    """
    extent = rest_extent(skeleton)
    if not (extent > 0 and math.isfinite(extent)):
        return "unknown", 1.0
    target = math.log(TYPICAL_HEIGHT_CM)
    name = min(UNITS, key=lambda u: abs(math.log(extent * UNITS[u]) - target))
    return name, UNITS[name]


def resolve_length_unit(length_unit=None, *, skeleton=None, path=None) -> tuple[str, float]:
    """The ``(name, cm_per_unit)`` a reader should use.

    Parameters
    ----------
    length_unit : str, float or None
        A key of :data:`UNITS`, a positive number of centimetres per file unit, or
        ``None`` to detect it from ``skeleton``.
    skeleton : Skeleton, optional
        Needed when ``length_unit`` is ``None``.
    path : str, optional
        Named in the error message.

    Returns
    -------
    name : str
        The unit's name; for a number, the matching key of :data:`UNITS` or ``"custom"``.
    cm_per_unit : float

    Raises
    ------
    ValueError
        For an unknown name or a non-positive number.
    """
    if length_unit is None:
        if skeleton is None:
            return "unknown", 1.0
        return detect_length_unit(skeleton)
    if isinstance(length_unit, str):
        key = length_unit.strip().lower()
        try:  # "2.54" from a command line is a number of cm per unit
            length_unit = float(key)
        except ValueError:
            pass
    if isinstance(length_unit, str):
        if key not in UNITS:
            raise ValueError(
                f"unknown length unit {length_unit!r}; expected one of {', '.join(UNITS)} "
                "or a number of centimetres per unit"
            )
        return key, UNITS[key]
    if isinstance(length_unit, numbers.Real) and not isinstance(length_unit, bool):
        cm = float(length_unit)
        if not (cm > 0 and math.isfinite(cm)):
            raise ValueError(f"length_unit must be a positive number of cm per unit, got {length_unit!r}")
        for name, value in UNITS.items():
            if math.isclose(cm, value, rel_tol=1e-9):
                return name, value
        return "custom", cm
    raise ValueError(f"length_unit must be a unit name or a number of cm per unit, got {length_unit!r}"
                     + (f" (reading {path})" if path else ""))
