"""Segment errors in joint positions (cm) under the played rebuild, and the bounds that make the
position-space programmes exact.

The rebuild is exactly :func:`keyposes.reconstruction.rebuilt_positions` with ``mode="slerp"``
(or ``"nlerp"``, what Blender plays, with ``rebuild="nlerp"``): between keys ``i < j`` a frame
``t`` gets ``a = (t - i) / (j - i)``, every joint's local rotation ``slerp(q_i, q_j, a)``
(``normalize((1 - a) q_i + a q_j)`` for nlerp; shorter arc), every local translation (offsets, replaced by position
channels where a joint has them) ``(1 - a) T_i + a T_j``, then forward kinematics. The error of
joint ``k`` at frame ``t`` is ``e_tk = |P_tk - P^_tk|`` (cm), and a joint weight ``w_k >= 0``
scales it (``w_k = 0``: the joint does not count). Two segment costs:

``"max"``  ``c(i, j) = max_{i<t<j, k} w_k e_tk``; ``"sse"``  ``c(i, j) = sum_{i<t<j, k} (w_k e_tk)^2``.

Both are evaluated by one numba kernel, frame by frame and joint by joint down the tree, that
stops as soon as the cost passes a given ``stop`` value, and that first looks at a *hint*: the
frame and joint that broke the last segment evaluated. A neighbouring segment (one frame longer
or shorter) usually breaks at the same place, so an infeasible segment typically costs the
forward kinematics of one chain at one frame. No table of segments is ever built.

Why long segments need not be evaluated (the proof the programmes rely on)
-----------------------------------------------------------------------
Write ``P_tk = p_t + Q_tk``: ``p`` the root joint's position (its translation, rebuilt
linearly), ``Q`` the root-relative part (which depends on rotations and non-root translations
only). For the root ``r`` and any joint ``k``, the triangle inequality gives

    |Q_tk - Q^_tk| <= e_tk + e_tr.                                                     (1)

*Lipschitz step.* Move from the pose at ``a = 0`` (frame ``i``) to the rebuilt pose at ``a``
one joint at a time. Slerp moves joint ``s``'s local rotation along the geodesic at constant
speed, so by the angle ``a theta_s(i, j)``, ``theta_s = 2 arccos |<q_is, q_js>| <= pi``; a
rotation by ``phi`` about joint ``s`` moves any point at distance ``rho`` from it by
``2 rho sin(phi / 2) <= rho phi``; the distance from joint ``s`` to a descendant ``k`` in any
pose is at most ``rho_sk``, the sum of the largest translation lengths on the path (lerped
translations never exceed the larger end). A translation change of joint ``c`` moves its
subtree rigidly by ``|dT_c| = a |T_jc - T_ic|``. Summing,

    |Q^_tk - Q_ik| <= a C_k(i, j),
    C_k = sum_{s proper ancestor of k} theta_s rho_sk + sum_{c on the path root -> k, c != root} |T_jc - T_ic|.   (2)

With (1) and the budgets ``b_k = E / w_k``, a segment whose worst weighted error is ``<= E``
needs, at every interior frame ``t`` and every counted joint ``k`` (with a counted root),

    |Q_tk - Q_ik| <= beta_k + a C_k,     beta_k = b_k + b_r.                             (3)

*Witness monotonicity.* Replace ``theta_s`` and ``|dT_c|`` by caps valid for every end ``j``
in a range of lengths. Then if (3) fails for some ``t`` and end ``j``, it fails for that ``t``
and every later end in the range, since ``a = (t - i) / (j - i)`` only falls: with
``g_k = max_t (|Q_tk - Q_ik| - beta_k) / (t - i)`` over the frames scanned, every length ``L``
in the range with ``g_k L > C_k`` fails. The ranges are tiers ``(h_m, h_m+1]`` of lengths
growing by 50 % (``_RATIO``), with caps = the exact largest angle / translation change over the frames
scanned so far plus the path length beyond (the angle between frames is a metric, so it is at
most the sum of the angles between consecutive frames), never more than the global caps (``pi``,
or twice the largest angle from frame 0; twice the largest translation change from frame 0).
A tier is ruled out when some joint passes the test at its shortest length; once the caps reach
the global ones the test holds for every longer length too. The same argument from the end frame
(``1 - a`` and ``Q_j``) bounds the starts of a segment ending at ``j``. The root itself is rebuilt
linearly, so its own error ``|p_t - p^_t| <= b_r`` is the linear-interpolation test of
``optimal.fewest_keys_max``, whose slope cone (componentwise, a relaxation of the Euclidean
norm) proves infeasibility for every longer segment once it is empty. The largest angle over
the frames scanned is taken from the smallest ``|<q_i, q_t>|`` through ``4 tan(theta / 4) >=
theta`` (no arccos per frame), and every cap is multiplied by ``1 + 1e-9`` so that rounding can
only make the bounds looser. The kernels are in :mod:`keyposes.selection.optimal._position_kernels`.

*nlerp.* Nlerp follows slerp's arc at another speed: the rotation angle between ``q_i`` and
``nlerp(q_i, q_j, a)`` is at most ``a 4 tan(theta / 4)`` (the blend moves along the chord at
constant speed ``2 sin(h / 2)``, ``h = theta / 2``, at least ``cos(h / 2)`` from 0, so its angle
seen from 0 grows at most at ``2 tan(h / 2)``, reached at the midpoint; ``docs/selectors.md`` has
the proof). So (2) and (3) hold with every angle cap ``theta`` replaced by ``4 tan(min(theta,
pi) / 4)``, which increases with ``theta``; nothing else changes (the root is lerped in both).

Joints with one or two rotation channels are rebuilt by ``rebuilt_positions`` through their
Euler angles, which leaves the slerp path; they are refused here (the data in
``../shared/data`` has none), rather than given a rebuild that differs from the library's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from keyposes.clip import Clip
from keyposes.kinematics import local_translations
from keyposes.motion import Motion, Skeleton
from keyposes.rotations import quat_to_matrix
from keyposes.selection.optimal._position_kernels import NLERP, SLERP, _chain_caps, _keys_cost, _segment, _workspace

__all__ = [
    "OBJECTIVES",
    "PositionModel",
    "keys_cost",
    "local_translations_cm",
    "position_model",
    "position_model_from_arrays",
    "segment_cost",
]

OBJECTIVES = ("max", "sse")
#: The rebuilds the kernels play exactly (joint rotations blended as quaternions).
REBUILDS = ("slerp", "nlerp")
_LOOSE = 1.0 + 1e-9  # caps are inflated by this factor so rounding never tightens a bound


@dataclass(frozen=True, eq=False)
class PositionModel:
    """Per-frame arrays the kernels need, from one :class:`~keyposes.clip.Clip`.

    Attributes
    ----------
    quats : ndarray of shape (n_frames, n_joints, 4)
        Local joint rotations (w, x, y, z), ``clip.quaternions``.
    trans : ndarray of shape (n_frames, n_joints, 3)
        Local translations in cm (offsets, replaced by position channels).
    positions : ndarray of shape (n_frames, n_joints, 3)
        ``clip.positions`` (cm), what the rebuild is compared with.
    rel : ndarray of shape (n_frames, n_joints, 3)
        ``positions`` minus the root joint's position (the ``Q`` of the module notes).
    parents : ndarray of shape (n_joints,), int64
    weights : ndarray of shape (n_joints,)
        ``w_k``, the loosest weight of each joint over the frames (``min_t frame_weights``):
        what the bounds use; 0 for joints that do not count on every frame.
    frame_weights : ndarray of shape (n_frames, n_joints)
        ``w_tk``, the weight of joint ``k`` at frame ``t``: what a segment's cost uses
        (``weights`` on every frame, unless per-frame budgets tighten some).
    need : ndarray of shape (n_joints,), bool
        Joints whose forward kinematics is needed (counted joints and their ancestors).
    chains : ndarray of shape (n_joints, depth + 1), int64
        ``chains[k, :n_chain[k]]``: the path root -> k.
    n_chain : ndarray of shape (n_joints,), int64
    theta_cap : ndarray of shape (n_joints,)
        Largest rotation angle between any two frames of each joint (radians, capped at pi).
    dtrans_cap : ndarray of shape (n_joints,)
        Largest change of each joint's translation between any two frames (cm).
    reach : ndarray of shape (n_joints,)
        Largest length of each joint's translation over the clip (cm): ``rho`` sums these.
    path_angle : ndarray of shape (n_frames, n_joints)
        Cumulative rotation angle of each joint along the clip (radians): the angle between
        frames ``s < t`` is at most ``path_angle[t] - path_angle[s]``.
    path_trans : ndarray of shape (n_frames, n_joints)
        Cumulative translation path length of each joint (cm), the same for translations.
    joint_names : tuple of str
    blend : int
        How rotations are played between keys: 0 slerp, 1 nlerp (:data:`REBUILDS`).
    """

    quats: np.ndarray
    trans: np.ndarray
    positions: np.ndarray
    rel: np.ndarray
    parents: np.ndarray
    weights: np.ndarray
    need: np.ndarray
    chains: np.ndarray
    n_chain: np.ndarray
    theta_cap: np.ndarray
    dtrans_cap: np.ndarray
    reach: np.ndarray
    path_angle: np.ndarray
    path_trans: np.ndarray
    joint_names: tuple[str, ...]
    frame_weights: np.ndarray
    blend: int = SLERP

    @property
    def rebuild(self) -> str:
        """``"slerp"`` or ``"nlerp"``."""
        return REBUILDS[self.blend]

    @property
    def n_frames(self) -> int:
        return self.quats.shape[0]

    @property
    def n_joints(self) -> int:
        return self.quats.shape[1]

    @property
    def counted(self) -> tuple[str, ...]:
        """Names of the joints with a positive weight on some frame."""
        on = np.asarray((self.frame_weights > 0).any(axis=0), dtype=bool)
        return tuple(n for n, w in zip(self.joint_names, on.tolist(), strict=True) if w)

    def kernel_args(self):
        """The model tuple ``m`` of the kernels (:mod:`~keyposes.selection.optimal._position_kernels`)."""
        return (
            self.quats,
            self.trans,
            self.positions,
            self.parents,
            self.weights,
            self.need,
            self.chains,
            self.n_chain,
            self.frame_weights,
            self.blend,
        )

    def bound_args(self, objective: str = "max"):
        """The arrays of the length bounds; ``fac[k]`` turns a threshold into ``beta_k``."""
        w, wr = self.weights, self.weights[0]
        fac = np.full(self.n_joints, np.inf)
        ok = (w > 0) & (wr > 0)
        ok[0] = False
        if objective == "sse":
            # (w_k e_k)^2 + (w_r e_r)^2 >= D^2 / (1/w_k^2 + 1/w_r^2) when e_k + e_r >= D
            fac[ok] = np.sqrt(1.0 / w[ok] ** 2 + 1.0 / wr**2)
        else:
            fac[ok] = 1.0 / w[ok] + 1.0 / wr
        theta = self.theta_cap
        if self.blend == NLERP:  # the angle nlerp turns per unit of blend (module notes)
            theta = 4.0 * np.tan(np.minimum(theta, np.pi) / 4.0) * _LOOSE
        C = np.empty(self.n_joints)
        _chain_caps(self.parents, self.reach, theta, self.dtrans_cap, C)
        return (
            self.quats,
            self.trans,
            self.rel,
            self.parents,
            self.reach,
            theta,
            self.dtrans_cap,
            self.path_angle,
            self.path_trans,
            C * _LOOSE,
            fac,
            self.blend,
        )


def _angle_from(q, ref):
    """Rotation angle (radians) between every ``q[t, k]`` and ``ref[k]``, shape (n_frames, n_joints)."""
    dot = np.abs(np.einsum("tkc,kc->tk", q, ref))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def _blend(rebuild: str) -> int:
    if rebuild not in REBUILDS:
        raise ValueError(
            f"the cm optimum plays joint rotations by {' or '.join(REBUILDS)}, not {rebuild!r} "
            "(an Euler-channel rebuild is budgeted by the count search)"
        )
    return REBUILDS.index(rebuild)


def position_model(
    clip: Clip, weights=None, *, frame_budgets=None, max_error: float | None = None, rebuild: str = "slerp"
) -> PositionModel:
    """The arrays the position-space kernels work on, from a clip.

    Parameters
    ----------
    clip : Clip
        From :func:`keyposes.features.make_clip`, with a skeleton (marker data has no joint
        rotations to slerp and is refused).
    weights : array_like of shape (n_joints,), optional
        ``w_k >= 0`` per joint (default 1 for every joint); see
        :mod:`keyposes.selection.optimal.joint_groups` for weights from body-part budgets.
    frame_budgets, max_error
        Per-frame budgets, see :func:`position_model_from_arrays`.
    rebuild : {"slerp", "nlerp"}
        How the keys are played: slerp (glTF engines, USD) or nlerp (Blender).

    Returns
    -------
    PositionModel
    """
    _blend(rebuild)
    skeleton = getattr(clip, "skeleton", None)
    if skeleton is None or clip.quaternions is None:
        raise ValueError("the position-space optimum needs a skeleton (marker data has no joint rotations)")
    # from the channels when there are any (a copy of offsets and position channels, ~10x faster
    # than recovering the translations from the positions, and the same to rounding)
    carrier = Motion(values=np.asarray(clip.channels, dtype=np.float64), frame_time=1.0, skeleton=skeleton)
    trans = local_translations(carrier) * float(getattr(clip, "cm_per_unit", 1.0))
    return position_model_from_arrays(
        skeleton,
        clip.positions,
        clip.quaternions,
        weights,
        translations=trans,
        frame_budgets=frame_budgets,
        max_error=max_error,
        rebuild=rebuild,
    )


def local_translations_cm(skeleton: Skeleton, positions, quaternions) -> np.ndarray:
    """Each joint's translation in its parent's frame, in cm, from world positions and rotations.

    ``T_k = W_p^T (P_k - P_p)`` with ``W_p`` the parent's world rotation (forward kinematics of
    the rotations alone), and ``T_root = P_root``: the offsets, replaced by position channels
    where a joint has them, times ``cm_per_unit``, as ``kinematics.local_translations`` gives
    them from the channels (equal to rounding), without needing the channels or the unit.
    """
    P = np.asarray(positions, dtype=np.float64)
    M = quat_to_matrix(np.asarray(quaternions, dtype=np.float64))
    W = np.empty_like(M)
    T = np.empty_like(P)
    for k, p in enumerate(skeleton.parents):
        if p < 0:
            W[:, k] = M[:, k]
            T[:, k] = P[:, k]
        else:
            W[:, k] = W[:, p] @ M[:, k]
            T[:, k] = np.einsum("fba,fb->fa", W[:, p], P[:, k] - P[:, p])
    return T


def position_model_from_arrays(
    skeleton: Skeleton,
    positions,
    quaternions,
    weights=None,
    *,
    translations=None,
    frame_budgets=None,
    max_error: float | None = None,
    rebuild: str = "slerp",
) -> PositionModel:
    """The same model from the arrays a selector receives (``Inputs.skeleton``, ``.positions``,
    ``.quaternions``): world joint positions (cm) and sign-continuous local rotations; the local
    translations (cm) are recovered from them unless given.

    ``frame_budgets`` (cm, shape (n_frames, n_joints), ``inf`` where none applies) tighten the
    budget of a joint on some frames, beside ``max_error`` ``E`` (the budget the weights refer
    to): joint ``k`` at frame ``t`` must have ``e_tk <= min(E / w_k, B_tk)``, i.e. the weight
    ``w_tk = max(w_k, E / B_tk)``. ``weights`` become the loosest, ``min_t w_tk``, for the
    bounds (docs/selectors.md, "Per-frame budgets")."""
    blend = _blend(rebuild)
    n_j = skeleton.n_joints
    short = [skeleton.names[j] for j in range(n_j) if len(skeleton.rotation_order(j)) in (1, 2)]
    if short:
        raise ValueError(f"joints with one or two rotation channels are not supported here: {', '.join(short[:5])}")
    roots = np.nonzero(np.asarray(skeleton.parents) < 0)[0]
    if roots.size != 1:
        raise ValueError(f"the position-space optimum needs one root joint, this skeleton has {roots.size}")
    w = np.ones(n_j) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (n_j,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"weights must be {n_j} finite values >= 0, one per joint")
    if not np.any(w > 0):
        raise ValueError("no joint counts: every weight is 0")
    n_f = np.asarray(positions).shape[0]
    fw = np.ascontiguousarray(np.broadcast_to(w, (n_f, n_j)), dtype=np.float64)
    if frame_budgets is not None:
        B = np.asarray(frame_budgets, dtype=np.float64)
        if B.shape != (n_f, n_j) or np.any(np.isnan(B)) or np.any(B <= 0):
            raise ValueError(f"frame budgets must be {n_f} x {n_j} values > 0 (inf where none applies)")
        if max_error is None or not max_error > 0:
            raise ValueError("frame budgets need the budget max_error (> 0) the weights refer to")
        fw = np.ascontiguousarray(np.maximum(fw, float(max_error) / B))
        w = fw.min(axis=0)
    parents = np.asarray(skeleton.parents, dtype=np.int64)
    quats = np.ascontiguousarray(quaternions, dtype=np.float64)
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    if quats.shape != positions.shape[:2] + (4,) or positions.shape[1:] != (n_j, 3):
        raise ValueError(f"positions {positions.shape} and quaternions {quats.shape} do not fit {n_j} joints")
    if translations is None:
        translations = local_translations_cm(skeleton, positions, quats)
    trans = np.ascontiguousarray(translations, dtype=np.float64)
    rel = np.ascontiguousarray(positions - positions[:, :1, :])
    need = np.asarray((fw > 0).any(axis=0), dtype=bool)
    for k in range(n_j - 1, -1, -1):
        if need[k] and parents[k] >= 0:
            need[parents[k]] = True
    depth = np.zeros(n_j, dtype=np.int64)
    for k in range(1, n_j):
        depth[k] = depth[parents[k]] + 1
    chains = np.zeros((n_j, int(depth.max()) + 1), dtype=np.int64)
    n_chain = depth + 1
    for k in range(n_j):
        c, node = [], k
        while node >= 0:
            c.append(node)
            node = parents[node]
        chains[k, : len(c)] = c[::-1]
    # caps over every pair of frames: angle(q_s, q_t) <= angle(q_s, q_0) + angle(q_0, q_t)
    theta_cap = np.minimum(math.pi, 2.0 * _angle_from(quats, quats[0]).max(axis=0)) * _LOOSE
    dtrans_cap = 2.0 * np.linalg.norm(trans - trans[:1], axis=-1).max(axis=0) * _LOOSE
    reach = np.linalg.norm(trans, axis=-1).max(axis=0) * _LOOSE
    step_angle = 2.0 * np.arccos(np.clip(np.abs(np.sum(quats[1:] * quats[:-1], axis=-1)), 0.0, 1.0))
    path_angle = np.zeros(quats.shape[:2])
    np.cumsum(step_angle, axis=0, out=path_angle[1:])
    path_trans = np.zeros(quats.shape[:2])
    np.cumsum(np.linalg.norm(np.diff(trans, axis=0), axis=-1), axis=0, out=path_trans[1:])
    return PositionModel(
        quats,
        trans,
        positions,
        rel,
        parents,
        w,
        need,
        chains,
        n_chain,
        theta_cap,
        dtrans_cap,
        reach,
        path_angle,
        path_trans,
        tuple(skeleton.names),
        fw,
        blend,
    )


# ---------------------------------------------------------------------------------------
# The segment kernel


def _check_budget(max_error) -> float:
    if isinstance(max_error, bool) or not isinstance(max_error, (int, float, np.floating, np.integer)):
        raise ValueError(f"max_error must be a number of centimetres, got {max_error!r}")
    if not (math.isfinite(max_error) and max_error >= 0):
        raise ValueError(f"max_error must be a finite number >= 0, got {max_error!r}")
    return float(max_error)


def _check_spacing(min_spacing) -> int:
    """``min_spacing`` as a whole number of frames >= 1, or a ``ValueError``."""
    if isinstance(min_spacing, bool) or not isinstance(min_spacing, (int, np.integer)) or min_spacing < 1:
        raise ValueError(f"min_spacing must be a whole number of frames >= 1, got {min_spacing!r}")
    return int(min_spacing)


def _objective(objective: str) -> bool:
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    return objective == "sse"


def segment_cost(model: PositionModel, i: int, j: int, *, objective: str = "max") -> float:
    """The exact cost of one segment (no early exit): max or sum of squares of ``w_k e_tk``."""
    sse = _objective(objective)
    hint = np.full(2, -1, dtype=np.int64)
    c, _ = _segment(model.kernel_args(), int(i), int(j), sse, np.inf, hint, _workspace(model.n_joints))
    return float(c)


def keys_cost(model: PositionModel, keys, *, objective: str = "max", stop: float = np.inf) -> float:
    """The cost of a key set: worst weighted joint error (cm) or total weighted squared error (cm^2).

    With a finite ``stop`` the evaluation ends once the cost exceeds it, and the value
    returned is then only known to exceed ``stop`` (cheap budget checks).
    """
    sse = _objective(objective)
    keys = np.asarray(keys, dtype=np.int64)
    c, _ = _keys_cost(model.kernel_args(), keys, sse, float(stop), _workspace(model.n_joints))
    return float(c)
