"""Blender reads the exports: one keyframe per key per curve, the rate, and the pose at every frame.

Runs where ``bpy`` (Blender as a module) is installed: ``.ci/run`` runs this file in its
Blender venv (bpy pins numpy to Blender's own, so it is kept out of the main test venv).
Blender plays a linear rotation as normalised linearly blended quaternion components (nlerp,
see ``tools/blender_eval.py``), not by slerp, so the pose is checked against the nlerp of the
exported keys at every frame (what Blender must show: to 0.01 cm) and against keyposes' slerp
rebuild at the keys (to 0.01 cm). Between keys Blender's pose differs from the slerp rebuild by
the nlerp-slerp gap, which depends on how far a joint turns between keys:
``benchmarks/export_blender.py`` measures it (``docs/export.md``).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import REPO

from builders import read_or_skip, walk_clips

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_eval as be  # noqa: E402

from keyposes.exporters import export  # noqa: E402
from keyposes.exporters._pose import key_poses, segments  # noqa: E402
from keyposes.kinematics import joint_positions  # noqa: E402
from keyposes.reconstruction import reconstruct  # noqa: E402
from keyposes.rotations import quat_normalize  # noqa: E402

CLIPS = walk_clips()


def _keys(motion, step):
    first = 1 if motion.reference_frame == 0 else 0
    return np.unique(np.r_[first : motion.n_frames - 1 : step, motion.n_frames - 1])


def _slerp_rebuild_cm(motion, keys):
    span = motion.frames(int(keys[0]), int(keys[-1]) + 1)
    return joint_positions(span, reconstruct(span, keys - keys[0], mode="slerp").values) * motion.cm_per_unit


def _nlerp_rebuild_cm(motion, keys):
    kp = key_poses(motion, keys)
    seg, a = segments(kp.key_rows, kp.n_span)
    q = quat_normalize((1 - a)[:, None, None] * kp.rotations[seg] + a[:, None, None] * kp.rotations[seg + 1])
    t = (1 - a)[:, None, None] * kp.translations[seg] + a[:, None, None] * kp.translations[seg + 1]
    return kp.positions_cm(q, t)


def _check_action(obj, n_keys, frames):
    curves = be.action_fcurves(obj.animation_data.action)
    assert curves
    for fc in curves:
        co = np.array([k.co[0] for k in fc.keyframe_points])
        assert len(co) == n_keys, f"{fc.data_path}[{fc.array_index}] has {len(co)} keyframes for {n_keys} keys"
        np.testing.assert_allclose(co, frames, atol=1e-3)
    return curves


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: p.name)
def test_blender_imports_gltf_keys(path, tmp_path):
    motion = read_or_skip(path)
    step = max(2, int(round(motion.fps / 10)))  # keys 0.1 s apart
    keys = _keys(motion, step)
    out = tmp_path / "keys.glb"
    export(motion, keys, out)
    scene = be.import_gltf(out)
    assert scene.render.fps == round(motion.fps)
    obj = be.armature(scene)
    rows = keys - keys[0]
    # the importer places keys at time * scene rate: the rate set from the file's extras
    frames = rows * motion.frame_time * scene.render.fps
    _check_action(obj, len(keys), frames)
    span_frames = np.arange(rows[-1] + 1) * motion.frame_time * scene.render.fps
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, span_frames)
    _check_pose(played, motion, keys)


def _check_pose(played, motion, keys):
    nlerp_err = np.linalg.norm(played - _nlerp_rebuild_cm(motion, keys), axis=-1).max()
    key_err = np.linalg.norm(played - _slerp_rebuild_cm(motion, keys), axis=-1)[keys - keys[0]].max()
    assert nlerp_err < 0.01, f"Blender's pose differs from the nlerp of the keys by {nlerp_err:.4f} cm"
    assert key_err < 0.01, f"Blender's key poses differ from keyposes' by {key_err:.4f} cm"


@pytest.mark.parametrize("path", CLIPS[:2] + CLIPS[3:], ids=lambda p: p.name)
def test_blender_imports_usd_keys(path, tmp_path):
    motion = read_or_skip(path)
    keys = _keys(motion, max(2, int(round(motion.fps / 10))))
    out = tmp_path / "keys.usdc"
    export(motion, keys, out)
    scene = be.import_usd(out, motion.fps)
    obj = be.armature(scene)
    rows = keys - keys[0]
    _check_action(obj, len(keys), rows)  # the USD importer keys at the time codes: frames
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, np.arange(rows[-1] + 1))
    _check_pose(played, motion, keys)
