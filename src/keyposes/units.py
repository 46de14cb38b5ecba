"""Length units of motion files, and detecting them from a skeleton's size.

BVH files do not state their length unit. A skeleton is a human, and a standing adult is
140 to 200 cm tall, so the size of the rest pose (offsets accumulated from the root,
no rotations needed) tells the unit.
"""

from __future__ import annotations

import contextlib
import math
import numbers
from dataclasses import dataclass

import numpy as np

__all__ = [
    "UNITS",
    "TYPICAL_HEIGHT_CM",
    "HUMAN_HEIGHT_CM",
    "UnitDetection",
    "rest_extent",
    "detect_length_unit",
    "detect_length_unit_detail",
    "resolve_length_unit",
    "resolve_length_unit_detail",
]

#: Centimetres per unit. ``"cmu"`` is the CMU database's own unit: its ASF files scale
#: lengths by 0.45 to inches (``length 0.45``), so one unit is 1/0.45 inch (5.644 cm).
UNITS: dict[str, float] = {
    "mm": 0.1,
    "cm": 1.0,
    "in": 2.54,
    "cmu": 2.54 / 0.45,
    # Decimetres: MakeHuman exports its 16.4-unit default human in them (164 cm).
    "dm": 10.0,
    "m": 100.0,
}

#: The height detection aims at, in centimetres: the geometric middle of the adult range.
TYPICAL_HEIGHT_CM = 170.0

#: Heights (cm) a human rest pose is expected to measure. Neighbouring units differ by at
#: least a factor 1.77 (CMU units to decimetres) and this range spans 1.43, so at most one unit
#: puts a skeleton inside it: a detection that lands inside is "high" confidence.
HUMAN_HEIGHT_CM = (140.0, 200.0)


@dataclass(frozen=True)
class UnitDetection:
    """How a motion's length unit was settled, and how sure that is.

    Attributes
    ----------
    name : str
        A key of :data:`UNITS`, ``"custom"`` or ``"unknown"``.
    cm_per_unit : float
    source : str
        ``"given"`` (the caller named it), ``"stated"`` (the file says it, e.g. ASF
        ``:units``), ``"detected"`` (from the rest-pose size) or ``"none"`` (degenerate
        skeleton, or no skeleton).
    confidence : str
        ``"high"`` for given and stated units and for a detection whose height lands in
        :data:`HUMAN_HEIGHT_CM`; ``"low"`` for a detection outside it (a child, a hand, a
        creature, or an unusual unit); ``"none"`` when nothing could be detected.
    extent : float or None
        The rest-pose extent in file units (:func:`rest_extent`), when measured.
    height_cm : float or None
        ``extent * cm_per_unit``.
    margin : float or None
        For a detection: the factor by which the skeleton could be larger or smaller before
        another unit would be chosen (>= 1; 1 means on a boundary). 1.33 is the most
        any detection between CMU units and decimetres can have.
    """

    name: str
    cm_per_unit: float
    source: str
    confidence: str
    extent: float | None = None
    height_cm: float | None = None
    margin: float | None = None

    def as_dict(self) -> dict:
        """Plain JSON-ready fields (what ``Motion.meta["length_unit_detection"]`` holds)."""
        return {
            "unit": self.name,
            "cm_per_unit": self.cm_per_unit,
            "source": self.source,
            "confidence": self.confidence,
            "extent": self.extent,
            "height_cm": self.height_cm,
            "margin": self.margin,
        }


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

    # Offsets near the float64 limit overflow when accumulated; the result is then nan.
    with np.errstate(over="ignore", invalid="ignore"):
        pos = rest_positions(skeleton)
        parts = [pos] + [(pos[p] + np.asarray(o, dtype=np.float64))[None] for p, o in skeleton.end_sites]
        points = np.concatenate(parts, axis=0)
        if points.size == 0 or not np.isfinite(points).all():
            return float("nan")
        extent = float((points.max(axis=0) - points.min(axis=0)).max())
    return extent if np.isfinite(extent) else float("nan")


def detect_length_unit(skeleton) -> tuple[str, float]:
    """Guess the length unit of a skeleton from its rest-pose size.

    The unit chosen is the one from :data:`UNITS` that makes the rest-pose extent
    (:func:`rest_extent`) closest to :data:`TYPICAL_HEIGHT_CM` (170 cm) on a log scale.
    The thresholds this implies lie at the geometric means between neighbouring units,
    e.g. extent ``h`` (file units)::

        h >= 537.6      -> "mm"   (170 cm / sqrt(0.1 * 1))
        106.7 .. 537.6  -> "cm"   (170 / sqrt(1 * 2.54))
        44.9 .. 106.7   -> "in"   (170 / sqrt(2.54 * 5.644))
        22.6 .. 44.9    -> "cmu"  (170 / sqrt(5.644 * 10))
        5.38 .. 22.6    -> "dm"   (170 / sqrt(10 * 100))
        h < 5.38        -> "m"

    so a skeleton is read as centimetres if it measures 107 to 538 units, as CMU units from
    23 to 45 (CMU skeletons measure about 25 to 35), as decimetres from 5.4 to 23 (MakeHuman's
    measure 15 to 17) and as metres below. The bands are wide because a rest pose is not a
    standing height: a T-pose measures the arm span, an A-pose less than the height. Every
    human skeleton of the corpus in ``docs/formats.md`` lands between 140 and 200 cm.
    :func:`detect_length_unit_detail` also says how sure the guess is.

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
    d = detect_length_unit_detail(skeleton)
    return d.name, d.cm_per_unit


def detect_length_unit_detail(skeleton) -> UnitDetection:
    """:func:`detect_length_unit` with the evidence: extent, height, margin and confidence.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    UnitDetection
        ``source="detected"``; ``confidence`` is ``"high"`` when the height lands in
        :data:`HUMAN_HEIGHT_CM`, else ``"low"``; ``"none"`` (unit ``"unknown"``) for a
        degenerate skeleton.
    """
    extent = rest_extent(skeleton)
    if not (extent > 0 and math.isfinite(extent)):
        return UnitDetection("unknown", 1.0, "none", "none")
    target = math.log(TYPICAL_HEIGHT_CM)
    ranked = sorted(UNITS, key=lambda u: UNITS[u])
    name = min(ranked, key=lambda u: abs(math.log(extent * UNITS[u]) - target))
    cm = UNITS[name]
    k = ranked.index(name)
    # The chosen unit's band of extents runs between the geometric means with its neighbours.
    hi = TYPICAL_HEIGHT_CM / math.sqrt(cm * UNITS[ranked[k - 1]]) if k > 0 else math.inf
    lo = TYPICAL_HEIGHT_CM / math.sqrt(cm * UNITS[ranked[k + 1]]) if k + 1 < len(ranked) else 0.0
    margin = min(hi / extent, extent / lo if lo > 0 else math.inf)
    height = extent * cm
    low_h, high_h = HUMAN_HEIGHT_CM
    return UnitDetection(
        name,
        cm,
        "detected",
        "high" if low_h <= height <= high_h else "low",
        extent=extent,
        height_cm=height,
        margin=margin,
    )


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
    d = resolve_length_unit_detail(length_unit, skeleton=skeleton, path=path)
    return d.name, d.cm_per_unit


def resolve_length_unit_detail(length_unit=None, *, skeleton=None, path=None) -> UnitDetection:
    """:func:`resolve_length_unit` with how the unit was settled (:class:`UnitDetection`)."""
    if length_unit is None:
        if skeleton is None:
            return UnitDetection("unknown", 1.0, "none", "none")
        return detect_length_unit_detail(skeleton)
    if isinstance(length_unit, str):
        key = length_unit.strip().lower()
        with contextlib.suppress(ValueError):  # "2.54" from a command line is a number of cm per unit
            length_unit = float(key)
    if isinstance(length_unit, str):
        if key not in UNITS:
            raise ValueError(
                f"unknown length unit {length_unit!r}; expected one of {', '.join(UNITS)} "
                "or a number of centimetres per unit"
            )
        return UnitDetection(key, UNITS[key], "given", "high")
    if isinstance(length_unit, numbers.Real) and not isinstance(length_unit, bool):
        cm = float(length_unit)
        if not (cm > 0 and math.isfinite(cm)):
            raise ValueError(f"length_unit must be a positive number of cm per unit, got {length_unit!r}")
        for name, value in UNITS.items():
            if math.isclose(cm, value, rel_tol=1e-9):
                return UnitDetection(name, value, "given", "high")
        return UnitDetection("custom", cm, "given", "high")
    raise ValueError(
        f"length_unit must be a unit name or a number of cm per unit, got {length_unit!r}"
        + (f" (reading {path})" if path else "")
    )
