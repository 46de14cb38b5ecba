"""AMASS motions (SMPL-family ``.npz``) as a skeletal :class:`~keyposes.motion.Motion`.

An AMASS file holds, per frame, one axis-angle rotation per joint of the SMPL kinematic
tree (radians, the joint's rotation relative to its parent) and the body's translation
(metres, Z up), in one of two layouts:

* SMPL+H: ``poses`` (T, 156) = 52 joints (22 body, 15 per hand), ``trans`` (T, 3),
  ``betas`` (16,), ``gender``, ``mocap_framerate``;
* SMPL-X: ``root_orient`` (T, 3), ``pose_body`` (T, 63), ``pose_jaw`` (T, 3),
  ``pose_eye`` (T, 6), ``pose_hand`` (T, 90) (and ``poses`` (T, 165), the same five
  concatenated), ``trans``, ``betas``, ``gender``, ``mocap_frame_rate``.

``poses`` of 72 values per frame (plain SMPL, 24 joints) is read too. The rotations become
Euler channels of the joint tree (each joint's order chosen away from gimbal lock, see
:func:`euler_channels`) so that every part of keyposes reads the clip as it reads a BVH file;
the quaternions the pipeline derives from them equal the file's rotations to rounding. The
root's position channels are ``trans`` plus the pelvis rest position, so that forward
kinematics gives the body model's joint positions.

Bone offsets are not in the file: they come from the user's body model
(:mod:`keyposes.io.smpl`). Without one every offset is zero, ``positions_known`` is
``False`` and keyposes chooses keys in rotation space and reports no joint position error.
The clip stays Z up (``up_axis="z"``), as AMASS stores it; figures and exports turn it.
"""

from __future__ import annotations

import os

import numpy as np
from scipy.spatial.transform import Rotation

from keyposes.errors import FormatError
from keyposes.io._npz import NpzArchive, open_npz
from keyposes.io.smpl import MAX_CM, BodyModel, Layout, layout_of_width, load_body_model
from keyposes.motion import POSITION_CHANNELS, Motion, Skeleton
from keyposes.rotations import AXES, euler_filter, quat_to_euler, quat_to_matrix, unwrap_degrees

__all__ = ["read_amass", "euler_channels", "holds_no_motion", "SMPLX_PARTS"]

#: The SMPL-X layout's named parts, in the order ``poses`` concatenates them, with their widths.
SMPLX_PARTS = (("root_orient", 3), ("pose_body", 63), ("pose_jaw", 3), ("pose_eye", 6), ("pose_hand", 90))
_RATE_NAMES = ("mocap_framerate", "mocap_frame_rate")
#: Frame rates outside this range cannot be measured (the other readers' limits: frame times
#: of 1 us to 1 h).
_FPS_RANGE = (1.0 / 3600.0, 1e6)
#: Euler orders tried per joint: the three cyclic ones, one per middle axis.
_ORDERS = ("ZXY", "XYZ", "YZX")


def read_amass(path, *, body_model=None, length_unit=None) -> Motion:
    """Read an AMASS ``.npz`` motion.

    Parameters
    ----------
    path : str or path-like
    body_model : str, path-like or BodyModel, optional
        The user's SMPL / SMPL+H / SMPL-X model file of the same layout (``.npz``, or a
        ``.pkl`` without chumpy). Gives the bone offsets of the clip's body (``betas``);
        without it the offsets are zero and ``positions_known`` is ``False``.
    length_unit : str or float, optional
        Overrides metres, the unit AMASS stores (a key of :data:`keyposes.units.UNITS` or
        centimetres per unit).

    Returns
    -------
    Motion
        ``format="amass"``, ``up_axis="z"``; one joint per model joint (24, 52 or 55),
        the root with ``Xposition Yposition Zposition`` and three rotation channels, every
        other joint with three rotation channels (degrees); ``values`` (T, 3 + 3 n_joints);
        ``frame_time = 1 / mocap_framerate``; ``meta``: ``layout``, ``gender``,
        ``n_betas``, ``body_model``, ``positions`` (where the joint positions come from),
        ``up_axis`` and ``surface_model_type`` when the file names one.

    Raises
    ------
    FormatError
        One line naming the file and the array: not an ``.npz``, a pickle, a missing array,
        a wrong shape, values that are not finite, a frame rate that is not positive, a body
        model of another layout.
    """
    p = os.fspath(path)
    with open_npz(p, "an AMASS .npz motion") as npz:
        layout, rotvecs = _poses(npz)
        n = rotvecs.shape[0]
        trans = _finite(npz, "trans", _numeric(npz, "trans", (n, 3)))
        fps = _rate(npz)
        betas = _finite(npz, "betas", _numeric(npz, "betas", None).reshape(-1)) if "betas" in npz else None
        gender = _text(npz, "gender")
        surface = _text(npz, "surface_model_type")
    _within_reach(npz_path=p, name="trans", a=trans)
    model = _model(body_model, layout, p)
    offsets = np.zeros((layout.n_joints, 3))
    root_position = trans
    if model is not None:
        rest = model.rest_joints(betas if betas is not None else np.zeros(0))
        parents = np.array(layout.parents)
        with np.errstate(all="ignore"):  # sums near the float limit: checked below
            offsets = rest - np.where(parents[:, None] >= 0, rest[np.maximum(parents, 0)], 0.0)
            root_position = trans + rest[0]
        if not (np.isfinite(rest).all() and np.isfinite(offsets).all()) or np.abs(rest).max() > MAX_CM / 100.0:
            raise FormatError(f"array 'betas': gives the body model {model.path} joints past {MAX_CM:g} cm", path=p)
        _within_reach(npz_path=p, name="trans", a=root_position)
    with np.errstate(all="ignore"):  # a rotation vector near the float limit: refused just below
        orders, angles = euler_channels(rotvecs)
    if not np.isfinite(angles).all():
        frame, joint = (int(i) for i in np.argwhere(~np.isfinite(angles))[0][:2])
        big = float(np.abs(rotvecs[frame, joint]).max())
        raise FormatError(
            f"array 'poses': the rotation of joint {layout.names[joint]} at frame {frame} is too "
            f"large to be a rotation (a component of {big:.3g} rad)",
            path=p,
        )
    channels = [tuple(f"{c}rotation" for c in order) for order in orders]
    channels[0] = POSITION_CHANNELS + channels[0]
    skeleton = Skeleton(names=layout.names, parents=np.array(layout.parents), offsets=offsets, channels=tuple(channels))
    values = np.concatenate([root_position, angles.reshape(n, -1)], axis=1)
    if length_unit is None:
        unit, cm = "m", 100.0
    else:
        from keyposes.units import resolve_length_unit

        unit, cm = resolve_length_unit(length_unit)
    meta = {
        "layout": layout.name,
        "gender": gender,
        "n_betas": None if betas is None else int(betas.size),
        "body_model": None if model is None else model.path,
        "positions": (
            f"from the body model {model.path} and the file's betas"
            if model is not None
            else "unavailable: no body model given (--body-model), so the bones have no lengths"
        ),
        "up_axis": "z",
    }
    if surface is not None:
        meta["surface_model_type"] = surface
    return Motion(
        values=values,
        frame_time=1.0 / fps,
        skeleton=skeleton,
        source=p,
        format="amass",
        length_unit=unit,
        cm_per_unit=cm,
        meta=meta,
        up_axis="z",
        positions_known=model is not None,
    )


def holds_no_motion(path) -> bool:
    """Whether ``path`` is an ``.npz`` archive with neither ``poses`` nor the SMPL-X parts
    (AMASS's per-subject ``shape.npz`` holds only ``betas`` and ``gender``), from the names of
    its members alone. A file that cannot be opened as a zip is not such a file: reading it
    gives its error. Folders given to a command leave these out."""
    import zipfile

    try:
        with zipfile.ZipFile(os.fspath(path)) as zf:
            names = {n[:-4] for n in zf.namelist() if n.endswith(".npy")}
    except (OSError, zipfile.BadZipFile, ValueError, RuntimeError, NotImplementedError, EOFError):
        return False
    return "poses" not in names and not any(part in names for part, _ in SMPLX_PARTS)


def euler_channels(rotvecs) -> tuple[list[str], np.ndarray]:
    """Axis-angle rotations as Euler channels, each joint's order chosen away from gimbal lock.

    Parameters
    ----------
    rotvecs : array_like of shape (n_frames, n_joints, 3)
        Axis-angle vectors, radians.

    Returns
    -------
    orders : list of str, length n_joints
        Per joint, the cyclic order (``"ZXY"``, ``"XYZ"`` or ``"YZX"``) whose middle angle
        stays furthest from +-90 degrees over the clip (ties: the first), so that the
        channels interpolate without a gimbal flip wherever the motion allows it.
    angles : ndarray of shape (n_frames, n_joints, 3)
        Degrees in that order, made continuous over time (unwrapped, then the Euler filter of
        :func:`keyposes.rotations.euler_filter`); ``euler_to_quat`` of them is the rotation
        of the file to rounding.
    """
    r = np.asarray(rotvecs, dtype=np.float64)
    n, j = r.shape[:2]
    xyzw = Rotation.from_rotvec(r.reshape(-1, 3)).as_quat()
    q = xyzw[:, [3, 0, 1, 2]].reshape(n, j, 4)
    # The middle angle b of a cyclic order "ijk" has sin b = R[i, k] (keyposes.rotations), and |b|
    # grows with |sin b|: the order kept is the one whose largest |R[i, k]| over the clip is least.
    m = quat_to_matrix(q)
    worst_middle = np.stack([np.abs(m[..., AXES[o[0]], AXES[o[2]]]).max(axis=0) for o in _ORDERS])  # (3, n_joints)
    choice = np.argmin(worst_middle, axis=0)
    angles = np.empty((n, j, 3))
    for c, order in enumerate(_ORDERS):
        joints = choice == c
        if joints.any():
            angles[:, joints] = quat_to_euler(q[:, joints], order)
    angles = euler_filter(unwrap_degrees(angles.reshape(n, -1)).reshape(n, j, 3))
    return [_ORDERS[int(c)] for c in choice], angles


def _within_reach(*, npz_path: str, name: str, a: np.ndarray) -> None:
    """Refuse metres past :data:`MAX_CM` (or not finite), naming the first frame."""
    with np.errstate(all="ignore"):
        bad = ~(np.abs(a) <= MAX_CM / 100.0)
    if bad.any():
        frame = int(np.argwhere(bad)[0][0])
        raise FormatError(
            f"array {name!r}: at frame {frame} the pelvis is {np.abs(a[frame]).max():.3g} m away, past {MAX_CM:g} cm",
            path=npz_path,
        )


def _model(body_model, layout: Layout, path: str) -> BodyModel | None:
    if body_model is None:
        return None
    model = body_model if isinstance(body_model, BodyModel) else load_body_model(body_model)
    if model.layout is not layout:
        raise FormatError(
            f"the motion is {layout.name} ({layout.n_joints} joints) and the body model {model.path} is "
            f"{model.layout.name} ({model.layout.n_joints} joints): give a {layout.name} model",
            path=path,
        )
    return model


def _numeric(npz: NpzArchive, name: str, shape) -> np.ndarray:
    """Array ``name`` as float64, of ``shape`` (None: any), else a FormatError naming it."""
    a = npz.array(name)
    if a.dtype.kind not in "fiu":
        raise npz.error(f"has dtype {a.dtype}, expected numbers", name)
    if shape is not None and a.shape != shape:
        want = "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise npz.error(f"has shape {a.shape}, expected {want}", name)
    return a.astype(np.float64)


def _finite(npz: NpzArchive, name: str, a: np.ndarray) -> np.ndarray:
    bad = ~np.isfinite(a)
    if bad.any():
        where = np.argwhere(bad)[0]
        at = f"frame {where[0]}" if a.ndim == 2 else f"index {tuple(int(i) for i in where)}"
        raise npz.error(f"holds a value that is not finite ({float(a[tuple(where)])!r}) at {at}", name)
    return a


def _poses(npz: NpzArchive) -> tuple[Layout, np.ndarray]:
    """The layout and the axis-angle rotations, shape (n_frames, n_joints, 3)."""
    parts_present = [name for name, _ in SMPLX_PARTS if name in npz]
    if "poses" not in npz and len(parts_present) < len(SMPLX_PARTS):
        missing = [name for name, _ in SMPLX_PARTS if name not in npz]
        also = f" (missing {', '.join(missing)})" if parts_present else ""
        raise npz.error(
            "missing: an AMASS motion has 'poses' (SMPL+H, SMPL-X) or the SMPL-X parts "
            f"{', '.join(name for name, _ in SMPLX_PARTS)}{also}",
            "poses",
        )
    poses = None
    if "poses" in npz:
        shape, _ = npz.header("poses")
        if len(shape) != 2 or layout_of_width(shape[1]) is None:
            raise npz.error(
                f"has shape {shape}, expected (n_frames, 156) (SMPL+H), (n_frames, 165) (SMPL-X) "
                "or (n_frames, 72) (SMPL)",
                "poses",
            )
        poses = _finite(npz, "poses", _numeric(npz, "poses", None))
    if len(parts_present) == len(SMPLX_PARTS):
        if poses is not None:
            n = poses.shape[0]
        else:
            shape, _ = npz.header("root_orient")
            if len(shape) != 2:
                raise npz.error(f"has shape {shape}, expected (n_frames, 3)", "root_orient")
            n = shape[0]
        parts = [_finite(npz, name, _numeric(npz, name, (n, width))) for name, width in SMPLX_PARTS]
        joined = np.concatenate(parts, axis=1)
        if poses is not None:
            if poses.shape != joined.shape:
                raise npz.error(f"has shape {poses.shape}; the SMPL-X parts make {joined.shape}", "poses")
            diff = np.abs(poses - joined).max(initial=0.0)
            if diff > 1e-6:
                raise npz.error(
                    f"differs from its SMPL-X parts (root_orient, pose_body, pose_jaw, pose_eye, "
                    f"pose_hand) by up to {diff:.3g} rad",
                    "poses",
                )
        poses = joined
    assert poses is not None
    if poses.shape[0] == 0:
        raise npz.error("holds no frames", "poses")
    layout = layout_of_width(poses.shape[1])
    assert layout is not None
    return layout, poses.reshape(poses.shape[0], layout.n_joints, 3)


def _rate(npz: NpzArchive) -> float:
    name = next((r for r in _RATE_NAMES if r in npz), None)
    if name is None:
        raise npz.error(f"missing: the frame rate is {' or '.join(map(repr, _RATE_NAMES))}", _RATE_NAMES[0])
    a = _numeric(npz, name, None)
    if a.size != 1:
        raise npz.error(f"has shape {a.shape}, expected one number (frames per second)", name)
    fps = float(a.reshape(-1)[0])
    if not (np.isfinite(fps) and fps > 0):
        raise npz.error(f"is {fps!r}, expected a positive number of frames per second", name)
    if not _FPS_RANGE[0] <= fps <= _FPS_RANGE[1]:
        raise npz.error(
            f"is {fps:g} frames per second, outside {_FPS_RANGE[0]:.3g} .. {_FPS_RANGE[1]:g}, the "
            "range keyposes measures clips in",
            name,
        )
    return fps


def _text(npz: NpzArchive, name: str) -> str | None:
    """A short text array (``gender``), or None when absent or not text."""
    if name not in npz:
        return None
    try:
        shape, dtype = npz.header(name)
    except FormatError:
        return None  # informational only: an unreadable gender does not stop the clip
    if dtype.kind not in "US" or int(np.prod(shape, dtype=np.int64)) != 1 or dtype.itemsize > 256:
        return None
    value = npz.array(name).reshape(-1)[0]
    text = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
    return text.strip() or None
