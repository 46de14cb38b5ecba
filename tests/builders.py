"""Builders the test modules share (imported as ``from builders import ...``; no test module
imports another)."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keyposes.clip import Clip
from keyposes.motion import Skeleton


def reference_rebuild(X, keys) -> np.ndarray:
    """Linear interpolation between ``keys``, column by column with ``np.interp``: an
    independent check of :func:`keyposes.reconstruction.interpolate`."""
    X = np.asarray(X, dtype=np.float64)
    keys = np.asarray(keys)
    t = np.arange(X.shape[0])
    return np.column_stack([np.interp(t, keys, X[keys, c]) for c in range(X.shape[1])])


def keys_by(method: str, clip, n_keys: int, *, features: str = "channels", **options) -> np.ndarray:
    """``n_keys`` keys of ``clip`` by ``method`` through the one door (``kp.select``), as every
    caller outside the package picks them."""
    import keyposes as kp

    return kp.select(kp.inputs_for(clip, method, features=features), method, kp.Budget(n_keys=n_keys), **options)


def synthetic_clip(n_frames=80, n_joints=5, seed=0):
    """A smooth random motion: rotation vectors and root path from filtered noise."""
    rng = np.random.default_rng(seed)
    kernel = np.hanning(15)
    kernel /= kernel.sum()

    def smooth_noise(*shape):
        x = np.cumsum(rng.normal(size=(n_frames, *shape)), axis=0)
        return np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, x)

    rotvec = 0.2 * smooth_noise(n_joints, 3)
    root = 3.0 * smooth_noise(3)
    q = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(n_frames, n_joints, 4)[..., [3, 0, 1, 2]]
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)  # small rotations: w > 0 is sign-continuous
    degrees = np.degrees(rotvec.reshape(n_frames, -1))
    channels = np.concatenate([root, degrees], axis=1)
    rotation_columns = np.r_[np.zeros(3, bool), np.ones(3 * n_joints, bool)]
    offsets = np.array([0.0, 10.0, 0.0])
    positions = (
        root[:, None, :]
        + np.cumsum(np.broadcast_to(offsets, (n_joints, 3)), axis=0)[None]
        + 2.0 * smooth_noise(n_joints, 3)
    )
    return Clip(
        channels=channels,
        rotation_columns=rotation_columns,
        positions=positions,
        quaternions=q,
        joint_names=tuple(f"j{i}" for i in range(n_joints)),
        fps=30.0,
    )


# --------------------------------------------------------------------------- figures and report
# Extractions and comparisons for the figure and report tests, built from the real types
# (Clip, Result, Extraction, Comparison), so a renamed field breaks these tests too.

JOINTS = (
    "Hips",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "Spine",
    "Neck",
    "Head",
    "LeftArm",
    "LeftForeArm",
    "RightArm",
    "RightForeArm",
)
PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 8, 10, 8, 12])
SUFFIX_JOINTS = (
    "joint_Root",
    "Hips",
    "UpperLeg_L",
    "LowerLeg_L",
    "Foot_L",
    "UpperLeg_R",
    "LowerLeg_R",
    "Foot_R",
    "Spine",
    "Neck",
    "Head",
    "UpperArm_L",
    "LowerArm_L",
    "UpperArm_R",
    "LowerArm_R",
)
HOSTILE = "<script>window.__pwned=1</script>"
HOSTILE_SOURCE = 'evil/"><img src=x onerror="window.__pwned=2">.bvh'


def walking_positions(n_frames=240, *, fps=120.0, speed_cm_s=120.0, heading_deg=0.0):
    """World joint positions (n_frames, 14, 3) in cm, y up, of a stick figure walking.

    The figure walks along +x (rotated by ``heading_deg`` about y), legs and arms swinging
    in the x-y plane, feet on the ground (y = 0) at the bottom of the stride.
    """
    t = np.arange(n_frames) / fps
    phase = 2 * np.pi * 1.0 * t
    P = np.zeros((n_frames, len(JOINTS), 3))
    root = np.stack([speed_cm_s * t, 95 + 2 * np.cos(2 * phase), np.zeros_like(t)], axis=1)
    P[:, 0] = root

    def limb(parent, angle, length, side_z):
        offset = np.stack([length * np.sin(angle), -length * np.cos(angle), np.full_like(angle, side_z)], 1)
        return P[:, parent] + offset

    for hip, knee, foot, sign, z in ((1, 2, 3, 1, 10.0), (4, 5, 6, -1, -10.0)):
        P[:, hip] = P[:, 0] + [0, -5, z]
        thigh = sign * 0.45 * np.sin(phase)
        P[:, knee] = limb(hip, thigh, 45, 0)
        P[:, foot] = limb(knee, thigh - 0.35 * (1 + np.sin(phase + sign * 1.2)) * 0.5, 43, 0)
    P[:, 7] = P[:, 0] + [0, 25, 0]
    P[:, 8] = P[:, 7] + [3, 30, 0]
    P[:, 9] = P[:, 8] + [2, 15, 0]
    for sh, el, sign, z in ((10, 11, -1, 18.0), (12, 13, 1, -18.0)):
        P[:, sh] = P[:, 8] + [0, 0, z]
        P[:, el] = limb(sh, sign * 0.4 * np.sin(phase), 55, 0)
    P[..., 1] -= P[..., 1].min()
    if heading_deg:
        a = np.radians(heading_deg)
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        P = P @ R.T
    return P


def make_extraction(
    P,
    R,
    keys,
    *,
    start=1,
    method="curves",
    embedding="tsne",
    joint_names=JOINTS,
    parents=PARENTS,
    source="walk/synthetic_walk.bvh",
    Y=None,
    curves=None,
    fps=120.0,
    channel_error=None,
    position_error=None,
    seconds=0.25,
):
    """An :class:`~keyposes.result.Extraction` of positions ``P`` rebuilt as ``R`` from ``keys``
    (rows), with its errors computed from them (``parents=None``: marker data)."""
    from keyposes.result import Errors, Extraction, Result
    from keyposes.settings import Settings

    P, R = np.asarray(P, dtype=float), np.asarray(R, dtype=float)
    keys = np.asarray(keys, dtype=np.int64)
    n = P.shape[0]
    dist = np.linalg.norm(P - R, axis=2)
    pe = np.nanmean(dist, axis=1) if position_error is None else np.asarray(position_error, dtype=float)
    ce = 0.8 * pe + 0.01 * np.nanmax(dist, axis=1) if channel_error is None else np.asarray(channel_error)
    skeleton = None
    if parents is not None:
        names = tuple(joint_names)
        skeleton = Skeleton(
            names=names, parents=parents, offsets=np.zeros((len(names), 3)), channels=tuple(() for _ in names)
        )
    clip = Clip(
        channels=P.reshape(n, -1),
        rotation_columns=np.zeros(P[0].size, bool),
        positions=P,
        quaternions=None,
        joint_names=tuple(joint_names),
        fps=fps,
        start=start,
        skeleton=skeleton,
    )
    wf, wj = np.unravel_index(np.nanargmax(dist), dist.shape)
    errors = Errors(
        mae=float(np.nanmean(ce)),
        rmse=float(np.sqrt(np.nanmean(ce**2))),
        max_abs=float(np.nanmax(ce)),
        max_abs_frame=int(np.nanargmax(ce)) + start,
        max_abs_channel=f"{joint_names[0]}.Xposition",
        position_mean_cm=float(np.nanmean(pe)),
        position_p99_cm=float(np.nanpercentile(pe, 99)),
        position_max_cm=float(np.nanmax(dist)),
        position_max_frame=int(wf) + start,
        position_max_joint=joint_names[wj],
    )
    settings = Settings(method=method, embedding=embedding or "tsne")
    embeds = settings.embeds
    result = Result(
        source=source,
        format="bvh",
        n_frames=n + start,
        frames_used=(start, start + n - 1),
        reference_frame=None,
        fps=fps,
        method=method,
        embedding=embedding if embeds else None,
        keys=tuple(keys + start),
        errors=errors,
        settings=settings,
        length_unit="cm",
        cm_per_unit=1.0,
        seconds=seconds,
    )
    return Extraction(
        result=result,
        clip=clip,
        Y=Y if embeds else None,
        curves=curves if embeds else None,
        rebuilt_positions=R,
        channel_error=ce,
        position_error=pe,
    )


def _interp(P, keys):
    flat = P.reshape(P.shape[0], -1)
    return reference_rebuild(flat, keys).reshape(P.shape)


def synthetic_extraction(
    *,
    n_frames=240,
    keys=None,
    start=1,
    method="curves",
    embedding="tsne",
    joint_names=JOINTS,
    source="walk/synthetic_walk.bvh",
    heading_deg=0.0,
    scale_error=1.0,
):
    """An extraction of the synthetic walk (``keys`` are rows; by default every 17th)."""
    P = walking_positions(n_frames, heading_deg=heading_deg)
    if keys is None:
        keys = np.unique(np.r_[np.arange(0, n_frames, 17), n_frames - 1])
    keys = np.asarray(keys, dtype=np.int64)
    # Exaggerate the rebuild error without moving the keys (error stays 0 there).
    R = P + scale_error * (_interp(P, keys) - P)
    t = np.linspace(0, 4 * np.pi, n_frames)
    curves = np.stack([10 * np.sin(t), 8 * np.cos(0.5 * t), 5 * np.sin(1.5 * t + 0.3)], axis=1)
    Y = curves + np.random.default_rng(0).normal(0, 0.3, curves.shape)
    return make_extraction(
        P,
        R,
        keys,
        start=start,
        method=method,
        embedding=embedding,
        joint_names=joint_names,
        source=source,
        Y=Y,
        curves=curves,
    )


def marker_extraction(keys=None):
    """Marker data as the pipeline gives it: no skeleton (parents None), gaps as NaN."""
    n_frames = 240
    P = walking_positions(n_frames)
    if keys is None:
        keys = np.unique(np.r_[np.arange(0, n_frames, 17), n_frames - 1])
    R = _interp(P, keys)
    P = P.copy()
    P[10:30, 0] = np.nan  # the first marker (the would-be root) drops out
    P[50, :] = np.nan  # a frame with nothing visible
    dist = np.linalg.norm(P - R, axis=2)
    pe = np.nanmean(np.where(np.isfinite(dist), dist, 0.0), axis=1)
    pe[50] = np.nan
    return make_extraction(
        P,
        R,
        keys,
        method="uniform",
        joint_names=tuple(f"M{i}" for i in range(len(JOINTS))),
        parents=None,
        position_error=pe,
        channel_error=np.nan_to_num(pe),
    )


def static_root_extraction(**kw):
    """The synthetic walk under an extra root joint that stays at the origin (as Bandai-Namco's
    ``joint_Root`` above ``Hips``), joints named with ``_L`` / ``_R`` suffixes."""
    base = synthetic_extraction(method="uniform", **kw)
    n = base.positions.shape[0]
    P = np.concatenate([np.zeros((n, 1, 3)), base.positions], axis=1)
    R = np.concatenate([np.zeros((n, 1, 3)), base.rebuilt_positions], axis=1)
    parents = np.r_[-1, PARENTS + 1]
    parents[1] = 0
    return make_extraction(
        P, R, base.key_rows, method="uniform", joint_names=SUFFIX_JOINTS, parents=parents, source=base.source
    )


def synthetic_comparison(*, n_frames=240, source="walk/synthetic_walk.bvh", joint_names=JOINTS, scale=1.0):
    """A comparison of four methods on the synthetic walk, same key count."""
    from keyposes.comparison import Comparison

    base = np.unique(np.r_[np.arange(0, n_frames, 17), n_frames - 1])
    k = len(base)
    uniform = np.unique(np.round(np.arange(k) * (n_frames - 1) / (k - 1)).astype(int))
    common = dict(n_frames=n_frames, source=source, joint_names=joint_names)
    results = {
        "curves:tsne": synthetic_extraction(keys=base, scale_error=1.0 * scale, **common),
        "uniform": synthetic_extraction(keys=uniform, method="uniform", scale_error=1.3 * scale, **common),
        "quaternion": synthetic_extraction(keys=base, method="quaternion", scale_error=1.6 * scale, **common),
        "optimal": synthetic_extraction(keys=base, method="optimal", scale_error=0.7 * scale, **common),
    }
    counts = np.arange(2, 31)
    error_curves = {
        "uniform": (counts, 20.0 / counts),
        "optimal": (counts, 12.0 / counts),
        "curves:tsne": (np.array([k]), np.array([results["curves:tsne"].result.errors.mae])),
    }
    return Comparison(
        source=source,
        n_frames=n_frames + 1,
        frames_used=(1, n_frames),
        n_keys=k,
        results=results,
        error_curves=error_curves,
    )


def hostile_joints():
    """Joint names with markup; the worst joint gets the script, so the tables show it."""
    names = list(JOINTS)
    worst = names.index(synthetic_extraction().result.errors.position_max_joint)
    names[worst] = HOSTILE
    names[0 if worst else 1] = "Right&Foot</script><!--"
    return tuple(names)


#: A two-joint, two-frame BVH (6 + 3 channels, one End Site): line 16 is MOTION, 17 "Frames: 2",
#: 18 "Frame Time", 19-20 the motion lines.
TINY_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 4 5 6 7 8 9
1.5 2.5 3.5 4.5 5.5 6.5 7.5 8.5 9.5
"""


# --------------------------------------------------------------------------- AMASS / SMPL-family
# Synthetic stand-ins with the real layouts (keyposes ships no SMPL- or AMASS-derived data):
# a made-up body of the SMPL tree, a model file whose arrays have the shapes and names of
# the official ones, and motions in the SMPL+H and SMPL-X layouts of AMASS.

#: Rest offsets of the 22 body joints from their parents, metres, y up (the models' own axes),
#: a made-up adult (the pelvis 25 cm below the model's origin, as in the official models, so
#: that ``trans`` holds the feet on the floor at z = 0): only the tree and the layout are the family's.
BODY_OFFSETS = np.array(
    [
        [0.0, -0.25, 0.02],
        [0.07, -0.09, 0.0],
        [-0.07, -0.09, 0.0],
        [0.0, 0.11, -0.02],
        [0.04, -0.38, 0.0],
        [-0.04, -0.38, 0.0],
        [0.0, 0.13, 0.02],
        [-0.01, -0.41, -0.04],
        [0.01, -0.41, -0.04],
        [0.0, 0.05, 0.0],
        [0.03, -0.06, 0.12],
        [-0.03, -0.06, 0.12],
        [0.0, 0.21, -0.03],
        [0.08, 0.12, -0.02],
        [-0.08, 0.12, -0.02],
        [0.0, 0.09, 0.05],
        [0.1, 0.05, -0.01],
        [-0.1, 0.05, -0.01],
        [0.26, -0.01, -0.02],
        [-0.26, -0.01, -0.02],
        [0.25, 0.01, 0.0],
        [-0.25, 0.01, 0.0],
    ]
)


def smpl_rest_joints(layout: str = "SMPL+H") -> np.ndarray:
    """Rest joint positions (n_joints, 3), metres, y up, of the made-up body in ``layout``."""
    from keyposes.io.smpl import LAYOUTS

    lay = LAYOUTS[layout]
    offsets = np.zeros((lay.n_joints, 3))
    offsets[:22] = BODY_OFFSETS
    for j in range(22, lay.n_joints):
        name, p = lay.names[j], lay.parents[j]
        sign = 1.0 if name.startswith("left") else -1.0
        if name in ("left_hand", "right_hand"):
            offsets[j] = [sign * 0.08, -0.01, 0.0]
        elif name == "jaw":
            offsets[j] = [0.0, -0.02, 0.06]
        elif name.endswith("_eye"):
            offsets[j] = [sign * 0.03, 0.05, 0.08]
        else:  # a finger joint: along the arm, the fingers spread in z
            finger = ("index", "middle", "pinky", "ring", "thumb").index(name.split("_")[1][:-1])
            offsets[j] = [sign * (0.09 if p in (20, 21) else 0.03), 0.0, 0.02 * (finger - 2)]
    rest = np.zeros_like(offsets)
    for j, p in enumerate(lay.parents):
        rest[j] = offsets[j] + (rest[p] if p >= 0 else 0.0)
    return rest


def body_model_arrays(layout: str = "SMPL+H", *, n_shape: int = 16, per_joint: int = 4, seed: int = 0) -> dict:
    """The arrays of a synthetic model file: ``v_template`` (V, 3), ``shapedirs`` (V, 3,
    n_shape), ``J_regressor`` (J, V) (each joint the mean of its own ``per_joint`` vertices),
    ``kintree_table`` (2, J) with the root's parent saved as 2**32 - 1, as the official files do."""
    from keyposes.io.smpl import LAYOUTS

    lay = LAYOUTS[layout]
    rng = np.random.default_rng(seed)
    rest = smpl_rest_joints(layout)
    v = np.repeat(rest, per_joint, axis=0) + rng.normal(scale=0.01, size=(lay.n_joints * per_joint, 3))
    reg = np.kron(np.eye(lay.n_joints), np.full((1, per_joint), 1.0 / per_joint))
    shapedirs = rng.normal(scale=0.01, size=(v.shape[0], 3, n_shape))
    kin = np.array([[2**32 - 1, *lay.parents[1:]], list(range(lay.n_joints))], dtype=np.int64)
    return {
        "v_template": v,
        "shapedirs": shapedirs,
        "J_regressor": reg,
        "kintree_table": kin,
        "f": np.zeros((1, 3), dtype=np.int64),
    }


def write_body_model(path, layout: str = "SMPL+H", **kw) -> dict:
    """Write :func:`body_model_arrays` to ``path`` (``.npz``); returns the arrays."""
    arrays = body_model_arrays(layout, **kw)
    np.savez(path, **arrays)
    return arrays


def amass_arrays(layout: str = "SMPL+H", *, n_frames: int = 90, fps: float = 60.0, seed: int = 0) -> dict:
    """The arrays of a synthetic AMASS motion: smooth axis-angle poses (radians) of every
    joint, the root turned to stand Z up as AMASS bodies do, a path walking along +x
    (metres), 16 betas; SMPL-X adds its named parts, which ``poses`` concatenates."""
    from keyposes.io.smpl import LAYOUTS

    lay = LAYOUTS[layout]
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / fps
    phase = rng.uniform(0, 2 * np.pi, size=(1, lay.n_joints, 3))
    amp = rng.uniform(0.05, 0.6, size=(1, lay.n_joints, 3))
    rot = amp * np.sin(2 * np.pi * 0.8 * t[:, None, None] + phase)
    stand = Rotation.from_euler("X", 90, degrees=True)
    turn = Rotation.from_rotvec(rot[:, 0] * 0.3)
    rot[:, 0] = (stand * turn).as_rotvec()
    trans = np.stack([1.2 * t, 0.05 * np.sin(3 * t), 1.18 + 0.02 * np.cos(4 * t)], axis=1)
    out = {
        "poses": rot.reshape(n_frames, -1),
        "trans": trans,
        "betas": rng.normal(size=16),
        "gender": np.array("female"),
    }
    if layout == "SMPL-X":
        poses = out["poses"]
        out.update(
            {
                "root_orient": poses[:, :3],
                "pose_body": poses[:, 3:66],
                "pose_jaw": poses[:, 66:69],
                "pose_eye": poses[:, 69:75],
                "pose_hand": poses[:, 75:],
                "mocap_frame_rate": np.array(fps),
                "surface_model_type": np.array("smplx"),
                "num_betas": np.array(16),
            }
        )
    else:
        out["mocap_framerate"] = np.array(fps)
    return out


def write_amass(path, layout: str = "SMPL+H", *, drop=(), **changes) -> dict:
    """Write :func:`amass_arrays` to ``path`` with arrays dropped (``drop``) or replaced
    (``changes``, e.g. ``trans=...``); returns what was written."""
    kw = {k: changes.pop(k) for k in ("n_frames", "fps", "seed") if k in changes}
    arrays = {**amass_arrays(layout, **kw), **changes}
    arrays = {k: v for k, v in arrays.items() if k not in drop}
    np.savez(path, **arrays)
    return arrays


def smpl_positions(arrays: dict, rest: np.ndarray, layout: str = "SMPL+H") -> np.ndarray:
    """World joint positions (n_frames, n_joints, 3), metres, of an AMASS motion on a body with
    rest joints ``rest``, by the SMPL rule (each joint's rotation about its rest position,
    ``trans`` added last) with scipy: the independent check of the reader."""
    from keyposes.io.smpl import LAYOUTS

    lay = LAYOUTS[layout]
    n = arrays["poses"].shape[0]
    r = arrays["poses"].reshape(n, lay.n_joints, 3)
    world_rot = [None] * lay.n_joints
    pos = np.zeros((n, lay.n_joints, 3))
    for j, p in enumerate(lay.parents):
        local = Rotation.from_rotvec(r[:, j])
        if p < 0:
            world_rot[j] = local
            pos[:, j] = rest[j] + arrays["trans"]
        else:
            world_rot[j] = world_rot[p] * local
            pos[:, j] = pos[:, p] + world_rot[p].apply(rest[j] - rest[p])
    return pos


#: The smallest ASF/AMC pair the readers' tests mutate and break (its line numbers are pinned
#: by tests/properties/test_readers_hostile.py).
TINY_ASF = """:version 1.10
:name T
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx ry rz
  end
:hierarchy
  begin
    root a
  end
"""
# TINY_ASF: line 3 ":units", 5 "length 0.45", 16 "direction", 17 "length 2", 23 "root a".

TINY_AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
a 90 0 0
2
root 1 2 3 0 0 90
a 0 10 20
"""
# TINY_AMC: line 3 frame 1, 4 root, 5 a, 6 frame 2, 7 root, 8 a.

# --------------------------------------------------------------------------- feet
# A walk whose contacts are known by construction (tests of contacts and foot skate).

PLANTED_NAMES = ("Hips", "LeftUpLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightFoot", "RightToeBase")
PLANTED_PARENTS = (-1, 0, 1, 2, 0, 4, 5)
FLOOR = 3.0  # cm: the floor is not at 0
ANKLE_UP = 8.0  # the ankle sits 8 cm above the sole


def planted_skeleton(names=PLANTED_NAMES, parents=PLANTED_PARENTS):
    n = len(names)
    return Skeleton(names=names, parents=np.array(parents), offsets=np.zeros((n, 3)), channels=((),) * n)


def planted_walk(*, step_frames=30, n_steps=6, jump_frames=24, hold_frames=15):
    """World positions (n, 7, 3) cm, y up, of feet that alternate plants and swings, then a
    jump with both feet off the floor, then a hold; and the contact mask of each foot joint
    (LeftFoot, LeftToeBase, RightFoot, RightToeBase) by construction.

    A planted foot stays exactly still on the floor; a swinging foot is 12 cm up from its
    first swing frame to its last (so no threshold is on a boundary), moving forward only on
    the interior swing frames, so its speed on the planted frames is 0."""
    frames = []
    contact = []
    left_x, right_x = 0.0, 30.0
    hips_y = 90.0
    for s in range(n_steps):
        swing_left = s % 2 == 0
        for t in range(step_frames):
            if swing_left:
                if 1 <= t <= step_frames - 2:
                    left_x += 60.0 / (step_frames - 2)
                lx, ly, rx, ry = left_x, 12.0, right_x, 0.0
                contact.append((False, False, True, True))
            else:
                if 1 <= t <= step_frames - 2:
                    right_x += 60.0 / (step_frames - 2)
                lx, ly, rx, ry = left_x, 0.0, right_x, 12.0
                contact.append((True, True, False, False))
            frames.append((lx, ly, rx, ry, hips_y))
        # both feet down for a few frames between steps
        for _ in range(6):
            frames.append((left_x, 0.0, right_x, 0.0, hips_y))
            contact.append((True, True, True, True))
    rise = [4 * a * (1 - a) for a in np.arange(1, jump_frames + 1) / (jump_frames + 1)]
    apex = len(frames) + int(np.argmax(rise))
    for up in rise:  # a jump: the hips rise and fall, both feet 20 cm up at least
        frames.append((left_x, 20.0 + 30 * up, right_x, 20.0 + 30 * up, hips_y + 30 * up))
        contact.append((False, False, False, False))
    first_hold = len(frames)
    for _ in range(hold_frames):
        frames.append((left_x, 0.0, right_x, 0.0, hips_y))
        contact.append((True, True, True, True))
    F = np.array(frames)
    n = len(F)
    P = np.zeros((n, 7, 3))
    P[:, 0] = np.stack([(F[:, 0] + F[:, 2]) / 2, F[:, 4], np.zeros(n)], axis=1)
    P[:, 1] = P[:, 0] + [-10, -40, 0]
    P[:, 4] = P[:, 0] + [10, -40, 0]
    for foot, toe, x, y, z in ((2, 3, F[:, 0], F[:, 1], -10.0), (5, 6, F[:, 2], F[:, 3], 10.0)):
        P[:, foot] = np.stack([x, FLOOR + ANKLE_UP + y, np.full(n, z)], axis=1)
        P[:, toe] = np.stack([x + 15.0, FLOOR + y, np.full(n, z)], axis=1)
    # the hold: both feet planted and the hips still, over the last frames
    return P, np.array(contact, dtype=bool), apex, (first_hold, n - 1)


#: Debian's Chromium, or the one ``KEYPOSES_CHROMIUM`` names, and the flags it needs on these
#: machines (no background networking: the network is closed).
CHROMIUM = os.environ.get("KEYPOSES_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@contextlib.contextmanager
def chromium_context(profile_dir):
    """A headless Chromium driven by Playwright (a fresh profile in ``profile_dir``, a 1200 x 900
    viewport), closed afterwards; skips the test without Playwright or Chromium."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright (pip install playwright) is absent")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install -y chromium, or set KEYPOSES_CHROMIUM)")
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(profile_dir),
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1200, "height": 900},
        )
        try:
            yield context
        finally:
            context.close()


def sample_cut(path, *, n: int = 11, step: int = 12, offset: int = 1):
    """``n`` frames of a clip, one in ``step`` from frame ``offset`` (by default the frame after
    its first, T-pose, frame), as a Motion of its own: a real clip small enough for the
    brute-force oracles."""
    from keyposes.io import read

    m = read(path)
    return m.replace(values=m.values[offset::step][:n].copy(), reference_frame=None)


def chain_motion(
    seed: int,
    n: int,
    *,
    root_sd: float = 2.0,
    root_integrations: int = 1,
    turn_deg: float = 25.0,
    limb_deg: float = 30.0,
):
    """A 4-joint chain (root, spine, arm, hand) with position channels on a child joint, as
    Bandai and Brekel files have, in random motion at 30 fps, 2 cm per unit: the root path a
    random walk of steps ``root_sd`` (integrated ``root_integrations`` times: 2 is smooth), its
    turns steps of ``turn_deg`` degrees, the spine's translation a small walk, the limbs' angles
    steps of ``limb_deg``."""
    from keyposes.motion import Motion

    rng = np.random.default_rng(seed)
    pos = ("Xposition", "Yposition", "Zposition")
    sk = Skeleton(
        ("root", "spine", "arm", "hand"),
        np.array([-1, 0, 1, 2]),
        [[0, 0, 0], [0, 10, 0], [5, 0, 0], [0, 8, 0]],
        [
            pos + ("Zrotation", "Xrotation", "Yrotation"),
            pos + ("Zrotation", "Yrotation", "Xrotation"),
            ("Xrotation", "Yrotation", "Zrotation"),
            (),
        ],
    )
    v = np.zeros((n, 15))
    root = rng.normal(0, root_sd, (n, 3))
    for _ in range(root_integrations):
        root = np.cumsum(root, axis=0)
    v[:, 0:3] = root
    v[:, 3:6] = np.cumsum(rng.normal(0, turn_deg, (n, 3)), axis=0)
    v[:, 6:9] = [0, 10, 0] + np.cumsum(rng.normal(0, 0.5, (n, 3)), axis=0)
    v[:, 9:15] = np.cumsum(rng.normal(0, limb_deg, (n, 6)), axis=0)
    return Motion(values=v, frame_time=1 / 30, skeleton=sk, cm_per_unit=2.0)


def addon_module(name: str):
    """``blender/keyposes_reduce/<name>.py`` of the Blender add-on, imported as a module of the
    package ``kp_addon`` without running the package's ``__init__`` (which needs bpy): the
    add-on's NumPy modules (``reduce``, ``played``, ``constraints``, ``keyfile``) import no bpy."""
    import importlib
    import sys
    import types

    if "kp_addon" not in sys.modules:
        package = types.ModuleType("kp_addon")
        package.__path__ = [str(Path(__file__).resolve().parents[1] / "blender" / "keyposes_reduce")]
        sys.modules["kp_addon"] = package
    return importlib.import_module(f"kp_addon.{name}")


def walk_clips() -> list:
    """The walks the Blender export tests play (the bundled sample and three other skeletons of
    the developer set: Bandai Namco, PyMO, 3ds Max-friendly CMU), as paths."""
    from conftest import REPO, SHARED_DATA

    return [
        REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh",
        SHARED_DATA / "other" / "bandai_namco" / "dataset-1_walk_normal_001.bvh",
        SHARED_DATA / "other" / "pymo" / "AV_8Walk_Meredith_HVHA_Rep1.bvh",
        SHARED_DATA / "other" / "cmu_3dsmax_friendly" / "131_01.bvh",
    ]


def read_or_skip(path):
    """``keyposes.read(path)``, or the test skipped where the file is absent (``../shared``)."""
    import keyposes

    if not Path(path).is_file():
        pytest.skip(f"{path} is absent")
    return keyposes.read(path)
