"""What the add-on's keys must hold beside the budget: the library's key constraints in Blender.

* **Forced frames** and the **least spacing** work with NumPy alone: every method honours them
  itself (:mod:`.reduce`: the optimal programme forbids segments across a forced frame or
  shorter than the spacing, greedy starts from the forced frames and splits only far enough
  from a key, uniform spaces keys evenly between forced frames), the exact optimum section by
  section between forced frames (``keyposes.selection.forced.fewest_by_sections``).
* **Contact, apex and hold keys** and the **foot drift** need the contacts the keyposes library
  finds (``keyposes.contacts.detect_contacts`` on the bones' heads in world space, z up, cm, at
  the scene's frame rate; ``keyposes.key_constraints.resolve_found`` for the rows they force
  and the per-frame budgets), so they need keyposes in Blender's Python, as ``exact`` does: one
  detector, the library's, rather than a second copy of its thresholds and hysteresis.

The per-frame budgets enter every method through one measure, :func:`.played.excess`: the largest of
``d_tk / a_tk`` times the budget ``E``, where ``a_tk`` is ``E`` lowered to the foot drift on
the frames of a contact span. It is at most ``E`` exactly when every joint is within its
budget on every frame, and it is the plain largest error (cm) without per-frame budgets, so
the count search, the repair and the check of what Blender plays compare it with ``E`` as
before.

This module imports no ``bpy``, so it is tested in the project's own test suite too.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from . import reduce

__all__ = ["Rules", "parse_frames", "user_rows", "check_spacing", "skeleton", "library_rules"]


@dataclass
class Rules:
    """The constraints on one reduction (rows of the sampled frames).

    Attributes
    ----------
    forced : ndarray of int64
        Rows that must be keys, sorted, the first and last included.
    min_spacing : int
        No two keys closer than this many frames.
    frame_budgets : ndarray of shape (n_frames, n_bones) or None
        cm per frame and bone (``inf`` where none applies), beside the budget.
    contacts : dict or None
        What the library found (``Contacts.to_json`` in scene frames, None values left out):
        stored on the new action as ``action["keyposes"]["contacts"]``.
    """

    forced: np.ndarray
    min_spacing: int = 1
    frame_budgets: np.ndarray | None = None
    contacts: dict | None = field(default=None)

    def allowance(self, max_error_cm: float, joints) -> np.ndarray | None:
        """``min(E, B)`` on the counted ``joints``, shape (n_frames, n_joints); None without
        per-frame budgets."""
        if self.frame_budgets is None:
            return None
        return np.minimum(self.frame_budgets[:, joints], float(max_error_cm))


def parse_frames(text: str) -> list[int]:
    """``"12, 40,96"``: whole scene frames, sorted and unique; a one-line ``ValueError``."""
    frames = set()
    for part in text.split(","):
        if part.strip():
            try:
                frames.add(int(part))
            except ValueError:
                raise ValueError(f"forced frames are whole frame numbers separated by commas, got {part.strip()!r}") \
                    from None
    return sorted(frames)


def user_rows(frames, lo: int, hi: int) -> np.ndarray:
    """Scene frames as rows of the frames ``lo .. hi`` reduced (a ``ValueError`` outside them)."""
    outside = [f for f in frames if not lo <= f <= hi]
    if outside:
        raise ValueError(f"forced frame {outside[0]} is outside the frames reduced ({lo}-{hi})")
    return np.asarray(frames, dtype=np.int64).reshape(-1) - lo


def check_spacing(forced: np.ndarray, min_spacing: int, lo: int) -> None:
    """A ``ValueError`` naming the two forced keys (scene frames) closer than the spacing."""
    if min_spacing > 1 and forced.size > 1:
        g = int(np.argmin(np.diff(forced)))
        if forced[g + 1] - forced[g] < min_spacing:
            raise ValueError(f"the forced keys {forced[g] + lo} and {forced[g + 1] + lo} are closer than the "
                             f"least spacing of {min_spacing} frames")


def _library(what: str):
    try:
        import keyposes
    except ImportError:
        raise ValueError(f"{what} needs the keyposes library in Blender's Python: "
                         f"{sys.executable} -m pip install keyposes") from None
    return keyposes


def skeleton(names, parents, what: str = "this"):
    """The library's ``Skeleton`` of the bones (names and parents are all its body parts and
    the position model use; three rotation channels per bone, as the pose bones have); a
    ``ValueError`` saying that ``what`` needs the library where it is not installed."""
    _library(what)
    try:
        from keyposes.motion import Skeleton
    except ImportError:
        raise ValueError(f"{what} needs the keyposes library in Blender's Python: "
                         f"{sys.executable} -m pip install keyposes") from None
    return Skeleton(names=tuple(names), parents=np.asarray(parents), offsets=np.zeros((len(names), 3)),
                    channels=tuple(("Zrotation", "Yrotation", "Xrotation") for _ in names))


def library_rules(world_cm, names, parents, fps: float, lo: int, *, forced_frames=(), min_spacing: int = 1,
                  contact_keys=False, apex_keys=False, hold_keys=False, foot_drift_cm=None, floor_cm=None,
                  contact_height_cm=5.0, contact_speed_m_s=0.5, min_contact=3, hold_frames=10) -> Rules:
    """The rules of the add-on's options, the contacts found by the library when asked for.

    Parameters
    ----------
    world_cm : ndarray of shape (n_frames, n_bones, 3)
        The bones' heads in world space (z up), cm, at every frame reduced.
    names, parents : the bones, parents first
    fps : float
        The scene's frames per second.
    lo : int
        The scene frame of row 0.
    forced_frames : sequence of int
        Scene frames that must be keys.

    Raises
    ------
    ValueError
        One line: a frame outside the range, forced keys closer than the spacing, a threshold
        out of range, or the library missing when contacts are needed.
    """
    n = world_cm.shape[0]
    rows = user_rows(forced_frames, lo, lo + n - 1)
    needs_contacts = contact_keys or apex_keys or hold_keys or foot_drift_cm is not None
    budgets = contacts = None
    if needs_contacts:
        what = "the contact options (keys at contacts, apexes and holds; the foot drift)"
        keyposes = _library(what)
        try:
            from keyposes.contacts import detect_contacts
            from keyposes.key_constraints import KeyConstraints, resolve_found
        except ImportError:
            raise ValueError(f"keyposes {keyposes.__version__} in Blender's Python finds no contacts for the add-on: "
                             f"{sys.executable} -m pip install -U keyposes") from None
        c = KeyConstraints(contact_keys=contact_keys, apex_keys=apex_keys, hold_keys=hold_keys,
                           foot_drift=foot_drift_cm, floor_height=floor_cm, contact_height=contact_height_cm,
                           contact_speed=contact_speed_m_s, min_contact=min_contact, hold_frames=hold_frames)
        found = detect_contacts(world_cm, names, skeleton(names, parents, what), fps, up=2, **c.contact_options())
        resolved = resolve_found(c, found, n_frames=n, start=lo, joint_names=names, numbering="frames")
        rows = np.union1d(rows, resolved.forced)
        budgets = resolved.frame_matrix(len(names))
        contacts = {k: v for k, v in found.to_json(None, start=lo).items() if v is not None}
    forced = reduce.forced_rows(rows, n)
    check_spacing(forced, int(min_spacing), lo)
    return Rules(forced, int(min_spacing), budgets, contacts)
