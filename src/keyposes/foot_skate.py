"""How much the feet of a rebuilt clip skate, against the original's contacts (pure NumPy).

Three measures, so that keyposes' figures can be set beside motion research papers':

* :func:`skate_cm`: PhysDiff's "Skate" (Yuan, Song, Iqbal, Vahdat & Kautz, "PhysDiff:
  Physics-Guided Human Motion Diffusion Model", ICCV 2023, section 5: the average horizontal
  displacement of the feet between adjacent frames in contact), joint version: the contact
  labels are the **original's** (:mod:`keyposes.contacts`), the displacement the rebuilt clip's.
* :func:`stance_drift_max_cm`: over every frame of every contact span of the original, the
  largest distance between the rebuilt contact joint and the original's at that frame: the
  slide an animator sees, since the original foot is still there.
* :func:`skating_ratio`: GMD's measure (Karunratanakul et al., "Guided Motion Diffusion for
  Controllable Human Motion Synthesis", ICCV 2023; korrawe/guided-motion-diffusion,
  ``data_loaders/humanml/utils/metrics.py``, ``calculate_skating_ratio``): the fraction of the
  ``n_frames - 1`` frame pairs in which some foot is under 5 cm in both frames and moves
  horizontally faster than 0.5 m/s, both in that pair and as a 5-frame mean
  (``scipy.ndimage.uniform_filter1d``, zero-padded, centred, as GMD). GMD measures one joint
  per foot, SMPL's "foot" (the toe) on a floor at height 0; here one joint per leg, the toe
  where the skeleton has one (the ankle otherwise, or each foot marker), at the height
  :class:`~keyposes.contacts.Contacts` gives it (above the clip's floor, less its clearance,
  about 0-2 cm for a toe).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from keyposes.contacts import DEFAULT_HEIGHT_CM, DEFAULT_SPEED_M_S, Contacts

__all__ = ["SKATE_FIELDS", "skate_cm", "skate_errors", "skating_pairs", "skating_ratio", "stance_drift_max_cm"]

#: The fields :func:`skate_errors` returns (cm, cm, fraction, fraction).
SKATE_FIELDS = ("skate_cm", "stance_drift_max_cm", "skating_ratio", "skating_ratio_original")
#: GMD's averaging window, frames.
GMD_WINDOW = 5


def _feet(contacts: Contacts, positions: ArrayLike) -> np.ndarray:
    P = np.asarray(positions, dtype=np.float64)
    return P[:, list(contacts.joints), :]


def skate_cm(contacts: Contacts, rebuilt: ArrayLike) -> float | None:
    """Mean horizontal displacement (cm per frame) of the rebuilt foot joints over the frame
    pairs ``(t, t + 1)`` in which the original has that joint in contact in both frames.

    Parameters
    ----------
    contacts : Contacts
        The original's contacts.
    rebuilt : array_like of shape (n_frames, n_joints, 3)
        The rebuilt clip's world joint positions, cm.

    Returns
    -------
    float or None
        None when the clip has no foot or no two adjacent frames in contact.
    """
    if not contacts.has_feet:
        return None
    F = _feet(contacts, rebuilt)
    both = contacts.in_contact[:-1] & contacts.in_contact[1:]
    if not both.any():
        return None
    horizontal = [a for a in range(3) if a != contacts.up]
    step = np.linalg.norm(np.diff(F[..., horizontal], axis=0), axis=-1)
    return float(step[both].mean())


def stance_drift_max_cm(contacts: Contacts, original: ArrayLike, rebuilt: ArrayLike) -> float | None:
    """The largest distance (cm) between a rebuilt foot joint and the original's, over the
    frames the original has that joint in contact; None without a foot or a contact."""
    if not contacts.has_feet or not contacts.in_contact.any():
        return None
    d = np.linalg.norm(_feet(contacts, rebuilt) - _feet(contacts, original), axis=-1)
    return float(np.nanmax(np.where(contacts.in_contact, d, np.nan)))


def skating_pairs(
    contacts: Contacts,
    positions: ArrayLike,
    fps: float,
    *,
    height_cm: float = DEFAULT_HEIGHT_CM,
    speed_m_s: float = DEFAULT_SPEED_M_S,
    window: int = GMD_WINDOW,
) -> np.ndarray | None:
    """The frame pairs GMD counts as skating, per leg: bool (n_frames - 1, n_legs), or None
    without a foot or with fewer than 2 frames (arguments as :func:`skating_ratio`)."""
    from scipy.ndimage import uniform_filter1d  # on use: import keyposes loads no scipy

    F = _feet(contacts, positions)
    if not contacts.has_feet or F.shape[0] < 2:
        return None
    toes = [leg[-1] for leg in contacts.legs]
    F = F[:, toes, :]
    height = F[..., contacts.up] - contacts.floor_cm - contacts.clearance_cm[toes]
    horizontal = [a for a in range(3) if a != contacts.up]
    vel = np.linalg.norm(np.diff(F[..., horizontal], axis=0), axis=-1) * fps / 100.0  # m/s, (n - 1, legs)
    vel = np.nan_to_num(vel, nan=0.0)
    avg = uniform_filter1d(vel, size=window, axis=0, mode="constant", origin=0)
    with np.errstate(invalid="ignore"):
        low = height < height_cm
    contact = low[:-1] & low[1:]
    return contact & (vel > speed_m_s) & (avg > speed_m_s)


def skating_ratio(
    contacts: Contacts,
    positions: ArrayLike,
    fps: float,
    *,
    height_cm: float = DEFAULT_HEIGHT_CM,
    speed_m_s: float = DEFAULT_SPEED_M_S,
    window: int = GMD_WINDOW,
) -> float | None:
    """GMD's skating ratio of ``positions`` (the original's or a rebuild's), in [0, 1].

    Parameters
    ----------
    contacts : Contacts
        The original's contacts: which joints, the up axis, floor and clearances.
    positions : array_like of shape (n_frames, n_joints, 3)
        World joint positions, cm.
    fps : float
    height_cm, speed_m_s, window
        GMD's thresholds (5 cm, 0.5 m/s) and averaging window (5 frames).

    Returns
    -------
    float or None
        None without a foot or with fewer than 2 frames.
    """
    skating = skating_pairs(contacts, positions, fps, height_cm=height_cm, speed_m_s=speed_m_s, window=window)
    if skating is None:
        return None
    return float(skating.any(axis=1).sum() / skating.shape[0])


def skate_errors(contacts: Contacts, original: ArrayLike, rebuilt: ArrayLike, fps: float) -> dict[str, float | None]:
    """The four :data:`SKATE_FIELDS` of a rebuild, every one None for a clip without feet."""
    return {
        "skate_cm": skate_cm(contacts, rebuilt),
        "stance_drift_max_cm": stance_drift_max_cm(contacts, original, rebuilt),
        "skating_ratio": skating_ratio(contacts, rebuilt, fps),
        "skating_ratio_original": skating_ratio(contacts, original, fps),
    }
