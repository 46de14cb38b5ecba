"""The fewest cubic keys for a cm budget, with the cubic rebuild in the segment test.

The rebuild is what a glTF ``CUBICSPLINE`` export of the keys plays (``keyposes export
--interpolation cubic``, :func:`keyposes.exporters.played_positions`): between keys ``i < j``
every joint's local rotation (quaternion components, key ``j`` on the short arc from key ``i``,
each frame in the hemisphere of the segment's blend) and local translation is a cubic Hermite
curve whose two tangents are fitted by least squares to the frames strictly inside the segment
(as deviations from the chord slope), the quaternion normalised, then forward kinematics. A
segment's curve depends only on its own frames, because glTF stores an in- and an out-tangent
per key: the out-tangent of key ``i`` and the in-tangent of key ``j`` belong to segment
``(i, j)`` alone. So "every counted joint within ``E`` on every frame" is a property of each
segment on its own, and the fewest keys are a shortest path over frames, as for the linear
rebuild (:mod:`keyposes.selection.optimal.positions`).

**Which segments are tried.** From each start ``i`` the ends are scanned forward; a scan stops
when the root's *cubic witness* proves that no longer segment can keep the root within its
budget ``b_r = E / w_r``: the root is played as a cubic polynomial ``c(t)`` in time with
``c(i) = p_i`` exactly (it is its own translation), and for every cubic the fourth divided
difference over five frames is zero, so if one is played within ``b_r`` at frames
``i + u_1 .. i + u_4`` (and exactly at ``i``), the data's divided difference satisfies
``|sum_m w_m p(u_m)| <= b_r sum_{m >= 1} |w_m|``. When two such stencils over the frames scanned
break it, no segment reaching past them works (it contains those frames), whatever its
tangents. Without ``max_segment`` every other segment is costed, so every edge that exists is
found and the count is the fewest over all key sets (``exact``); with it, the count is only an
upper bound unless every scan ended by the witness before the cap. The witness constrains the
root only: on a clip whose root stays still it rarely fires, and the scan then costs
``O(n^2)`` segments (each stopping at its first failing frame and joint).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keyposes.clip import Clip
from keyposes.selection.optimal import _cubic_kernels as kern
from keyposes.selection.optimal.position_cost import PositionModel, _check_budget, _check_spacing, position_model

__all__ = ["FewestCubicKeys", "cubic_keys_error", "cubic_positions", "fewest_cubic_keys"]


@dataclass(frozen=True, eq=False)
class FewestCubicKeys:
    """The fewest cubic keys within a position budget.

    Attributes
    ----------
    keys : ndarray of int64
    max_error : float
        The budget on ``w_k e_tk`` (cm with unit weights).
    error : float
        The worst weighted joint error of the cubic rebuild of ``keys``.
    exact : bool
        No smaller key set meets the budget (always without ``max_segment``).
    segments_costed : int
    """

    keys: np.ndarray
    max_error: float
    error: float
    exact: bool
    segments_costed: int

    @property
    def n_keys(self) -> int:
        return int(self.keys.shape[0])


def _model(clip: Clip | PositionModel, weights=None, frame_budgets=None, max_error=None) -> PositionModel:
    if isinstance(clip, PositionModel):
        return clip
    return position_model(clip, weights, frame_budgets=frame_budgets, max_error=max_error)


def _arrays(model: PositionModel) -> tuple:
    """The arrays of the cubic kernels: the model tuple without its rotation blend (cubic keys
    blend quaternion components along the fitted curve, whatever a linear target does)."""
    return model.kernel_args()[:9]


def cubic_positions(clip: Clip | PositionModel, keys) -> np.ndarray:
    """Joint positions (cm) of the cubic rebuild from ``keys`` (clip rows), shape (n_frames, n_joints, 3).

    Equal (to rounding) to what the glTF ``CUBICSPLINE`` export of the same keys plays; key
    frames equal ``clip.positions``.
    """
    model = _model(clip)
    keys = np.asarray(keys, dtype=np.int64)
    out = np.empty(model.positions.shape)
    kern.play(model.quats, model.trans, model.parents, keys, kern.workspace(model.n_joints), out)
    out[keys] = model.positions[keys]
    return out


def cubic_keys_error(clip: Clip | PositionModel, keys, *, weights=None) -> float:
    """The worst weighted joint error (cm) of the cubic rebuild from ``keys`` (clip rows)."""
    model = _model(clip, weights)
    return float(kern.keys_cost(_arrays(model), np.asarray(keys, dtype=np.int64), kern.workspace(model.n_joints)))


def fewest_cubic_keys(
    clip: Clip | PositionModel,
    max_error: float,
    *,
    weights=None,
    max_segment: int | None = None,
    frame_budgets=None,
    min_spacing: int = 1,
) -> FewestCubicKeys:
    """The fewest keys whose cubic rebuild keeps every counted joint within ``max_error`` cm.

    Parameters
    ----------
    clip : Clip or PositionModel
        With a skeleton.
    max_error : float
        ``E``: ``w_k e_tk <= E`` at every frame and counted joint.
    weights : array_like of shape (n_joints,), optional
        As :func:`keyposes.selection.optimal.positions.fewest_keys`.
    max_segment : int, optional
        Longest segment tried, in frames (default: none, exact).
    frame_budgets : array_like of shape (n_frames, n_joints), optional
        Per-frame budgets in cm beside ``max_error`` (``inf`` where none applies; ignored when
        a model is given, which carries its own), as the linear optimum's. Still exact: a
        segment's test weighs each frame's error by its own budget, and the root's witness
        proves with the root's loosest budget.
    min_spacing : int
        No two keys closer than this many frames (only segments this long are tried); a
        ``ValueError`` when no such key set meets the budget.

    Returns
    -------
    FewestCubicKeys
    """
    budget = _check_budget(max_error)
    model = _model(clip, weights, frame_budgets, budget if frame_budgets is not None else None)
    gap = _check_spacing(min_spacing)
    n = model.n_frames
    if n < 2:
        raise ValueError(f"a clip needs at least 2 frames to have key frames, this one has {n}")
    if max_segment is None:
        max_seg = n - 1
    else:
        if isinstance(max_segment, bool) or int(max_segment) != max_segment or max_segment < 1:
            raise ValueError(f"max_segment must be a positive whole number of frames, got {max_segment!r}")
        max_seg = min(int(max_segment), n - 1)
    parent, costed, uncut = kern.bfs(_arrays(model), budget, max_seg, gap, kern.workspace(model.n_joints))
    if parent[n - 1] < 0:
        raise ValueError(
            f"no cubic key set with keys at least {gap} frames apart keeps every joint within the {budget:g} cm budget"
        )
    keys = [n - 1]
    while keys[-1] != 0:
        keys.append(int(parent[keys[-1]]))
    k = np.array(keys[::-1], dtype=np.int64)
    return FewestCubicKeys(k, budget, cubic_keys_error(model, k), bool(uncut), int(costed))
