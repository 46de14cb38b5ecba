"""What a set of keys keeps of a clip: the rebuilt arrays and every error measure.

Channels are rebuilt by linear interpolation, as the paper does, and compared as the paper's
formula says (rotations as angles); joint positions are rebuilt by the ``rebuild`` mode and
compared in centimetres. Frame indices here are rows of the clip; :class:`keyposes.result.Errors`
turns them into file frames.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from keyposes import metrics
from keyposes.clip import NO_POSITIONS, Clip
from keyposes.contacts import Contacts, clip_contacts
from keyposes.errors import SettingsError
from keyposes.foot_skate import SKATE_FIELDS, skate_errors
from keyposes.reconstruction import MODES, interpolate, rebuilt_positions
from keyposes.storage import INTERPOLATIONS

__all__ = ["Evaluation", "error_of_keys", "evaluate", "played_positions"]


def played_positions(
    clip: Clip, keys: ArrayLike, *, rebuild: str = "slerp", interpolation: str = "linear"
) -> NDArray[np.float64]:
    """Joint (marker) positions in cm of the clip played from ``keys`` (clip rows).

    ``interpolation="linear"``: :func:`keyposes.reconstruction.rebuilt_positions` with
    ``mode=rebuild``. ``"cubic"``: what the glTF ``CUBICSPLINE`` export of the keys plays
    (tangents fitted per segment; :func:`keyposes.selection.optimal.cubic.cubic_positions`), whatever
    the rebuild (quaternion components are blended, then normalised, in every target).
    """
    if interpolation not in INTERPOLATIONS:
        raise SettingsError(f"unknown interpolation {interpolation!r}; choose one of {', '.join(INTERPOLATIONS)}")
    if interpolation == "linear":
        return rebuilt_positions(clip, keys, mode=rebuild)
    keys = np.asarray(keys, dtype=np.int64)
    if clip.quaternions is None:  # marker data: each coordinate its own Hermite curve
        from keyposes.exporters._tangents import evaluate_cubic, fit_tangents

        flat = clip.positions.reshape(clip.n_frames, -1)
        a, b = fit_tangents(keys, flat, 1.0)
        out = evaluate_cubic(keys.astype(np.float64), flat[keys], a, b, np.arange(clip.n_frames, dtype=np.float64))
        return out.reshape(clip.positions.shape)
    from keyposes.selection.optimal.cubic import cubic_positions

    return cubic_positions(clip, keys)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """What a set of keys keeps of a clip (every array indexed by clip row).

    Attributes
    ----------
    rebuilt_channels : ndarray of shape (n_frames, n_channels)
        The channels rebuilt by linear interpolation (the paper's reconstruction).
    rebuilt_positions : ndarray of shape (n_frames, n_joints, 3)
        Joint positions of the rebuilt clip (``rebuild`` mode), centimetres.
    channel_error : ndarray of shape (n_frames,)
        Mean absolute channel error of each frame (degrees and file units).
    position_error : ndarray of shape (n_frames,)
        Mean joint position error of each frame, centimetres (NaN where ``clip.positions_known``
        is False).
    errors : dict
        :func:`keyposes.metrics.channel_errors` and :func:`~keyposes.metrics.position_errors`
        merged; frames are clip rows, the worst channel a column index; the position entries
        are None for a clip whose positions are not known.
    """

    rebuilt_channels: NDArray[np.float64]
    rebuilt_positions: NDArray[np.float64]
    channel_error: NDArray[np.float64]
    position_error: NDArray[np.float64]
    errors: dict[str, Any]


def evaluate(
    clip: Clip,
    keys: ArrayLike,
    *,
    rebuild: str = "slerp",
    interpolation: str = "linear",
    contacts: Contacts | None = None,
) -> Evaluation:
    """Rebuild ``clip`` from ``keys`` (clip rows) and measure the errors.

    Parameters
    ----------
    clip : Clip
    keys : array_like of int, shape (n_keys,)
        Sorted unique clip rows, the first and last included.
    rebuild : {"slerp", "nlerp", "euler", "linear"}
        Joint positions from slerped joint rotations (glTF engines, USD), nlerped ones
        (Blender's quaternion curves), or forward kinematics of the linearly rebuilt channels
        (``"euler"`` = ``"linear"``: Euler curves).
    interpolation : {"linear", "cubic"}
        ``"cubic"``: joint positions of the cubic keys (:func:`played_positions`).
    contacts : Contacts, optional
        The original's foot contacts, for the skate measures
        (:func:`keyposes.foot_skate.skate_errors`); found with the defaults when not given.

    Returns
    -------
    Evaluation

    Examples
    --------
    >>> import keyposes as kp
    >>> clip = kp.make_clip(kp.read(kp.sample_path()))
    >>> ev = evaluate(clip, [0, clip.n_frames // 2, clip.n_frames - 1])
    >>> ev.position_error.shape == (clip.n_frames,), ev.errors["position_max_cm"] > 0
    (True, True)
    """
    if rebuild not in MODES:
        raise SettingsError(f"unknown rebuild {rebuild!r}; choose one of {', '.join(MODES)}")
    keys = np.asarray(keys, dtype=np.int64)
    X_r = interpolate(clip.channels, keys)
    P_r = played_positions(clip, keys, rebuild=rebuild, interpolation=interpolation)
    errors = metrics.channel_errors(clip.channels, X_r, clip.rotation_columns)
    if clip.positions_known:
        errors.update(metrics.position_errors(clip.positions, P_r, clip.joint_names))
        position_error = metrics.position_distances(clip.positions, P_r).mean(axis=1)
        contacts = clip_contacts(clip) if contacts is None else contacts
        errors.update(skate_errors(contacts, clip.positions, P_r, clip.fps))
    else:  # no bone lengths: no position or foot error to report (None in the record, NaN per frame)
        errors.update(dict.fromkeys(metrics.POSITION_ERROR_FIELDS))
        errors.update(dict.fromkeys(SKATE_FIELDS))
        position_error = np.full(clip.n_frames, np.nan)
    return Evaluation(
        rebuilt_channels=X_r,
        rebuilt_positions=P_r,
        channel_error=metrics.frame_channel_error(clip.channels, X_r, clip.rotation_columns),
        position_error=position_error,
        errors=errors,
    )


def error_of_keys(
    clip: Clip,
    measure: str,
    *,
    rebuild: str = "slerp",
    interpolation: str = "linear",
    budgets: NDArray[np.float64] | None = None,
) -> Callable[[NDArray[np.int64]], float]:
    """``keys -> error``: the ``measure`` (one of :data:`keyposes.metrics.MEASURES`) of the
    clip rebuilt from ``keys`` (positions as :func:`played_positions` plays them), for an error
    budget; cm for ``position_*``, channel units else.

    With ``budgets`` (per-frame and joint budgets in cm, shape (n_frames, n_joints), for
    ``position_max_cm`` only), the error is ``E * max_tk e_tk / budgets_tk`` with ``E`` the
    largest finite budget: within ``E`` exactly when every joint is within its budget on every
    frame."""
    if measure not in metrics.MEASURES:
        raise SettingsError(f"unknown error measure {measure!r}; choose one of {', '.join(metrics.MEASURES)}")
    if budgets is not None:
        if measure != "position_max_cm":
            raise SettingsError(f"per-frame budgets go with the worst joint error (position_max_cm), not {measure}")
        B = np.asarray(budgets, dtype=np.float64)
        E = float(np.max(B[np.isfinite(B)]))

        def scaled(keys: NDArray[np.int64]) -> float:
            d = metrics.position_distances(
                clip.positions, played_positions(clip, keys, rebuild=rebuild, interpolation=interpolation)
            )
            with np.errstate(invalid="ignore"):
                r = np.where(np.isfinite(B), d / B, 0.0)
            return float(E * np.nanmax(r))

        return scaled
    if measure in metrics.POSITION_MEASURES:
        if not clip.positions_known:
            raise SettingsError(
                f"error measure {measure}: {NO_POSITIONS}; or budget a channel measure (--error-measure mae or max_abs)"
            )

        def error(keys: NDArray[np.int64]) -> float:
            P_r = played_positions(clip, keys, rebuild=rebuild, interpolation=interpolation)
            return float(metrics.position_errors(clip.positions, P_r)[measure])

        return error

    def channel_error(keys: NDArray[np.int64]) -> float:
        X_r = interpolate(clip.channels, keys)
        return float(metrics.channel_errors(clip.channels, X_r, clip.rotation_columns)[measure])

    return channel_error
