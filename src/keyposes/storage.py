"""What a set of whole-pose keys stores, in floats: the measure beside the key count.

Keys that hold a whole pose share their time: ``n_keys`` times, and at each key one value per
animated component (``values_per_key``). A cubic key (glTF ``CUBICSPLINE``, a Bezier key with
its handles) stores an in-tangent, the value and an out-tangent per component, three times as
many values. So

    stored_floats = n_keys * (1 + values_per_key)          (linear)
    stored_floats = n_keys * (1 + 3 * values_per_key)      (cubic)

Counting keys alone hides that a cubic key costs three linear ones (``docs/export.md``).
"""

from __future__ import annotations

__all__ = ["INTERPOLATIONS", "stored_floats"]

#: How values are played between keys: straight (slerp / nlerp / lerp) or cubic Hermite.
INTERPOLATIONS = ("linear", "cubic")


def stored_floats(n_keys: int, values_per_key: int, interpolation: str = "linear") -> int:
    """Floats stored by ``n_keys`` whole-pose keys of ``values_per_key`` components each.

    Examples
    --------
    >>> stored_floats(63, 96), stored_floats(85, 96, "cubic")
    (6111, 24565)
    """
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"unknown interpolation {interpolation!r}; choose one of {', '.join(INTERPOLATIONS)}")
    per_value = 3 if interpolation == "cubic" else 1
    return int(n_keys) * (1 + per_value * int(values_per_key))
