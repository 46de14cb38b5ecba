"""Blender's FBX importer reads keyposes' FBX: one keyframe per key on every curve, the rate, the unit, the poses.

Runs where ``bpy`` (Blender as a module) is installed: ``.ci/run`` runs it in its Blender venv.
Blender's importer (``io_scene_fbx``, binary FBX 7.1 and later) sets the scene's rate from the
file's ``GlobalSettings``, converts FBX centimetres to Blender metres and FBX's Y-up to
Blender's Z-up, and turns each node's Euler curves into quaternion F-curves keyed at the union
of the curves' key times. So the checks are: every F-curve holds exactly one keyframe per key
pose, at the key's frame; the scene plays at the clip's rate; and the pose Blender shows at each
key is the file's within 0.01 cm (in centimetres after Blender's metres: the unit is right).
Between keys Blender blends the quaternion components it made (nlerp), neither FBX's Euler
blend nor keyposes' slerp; ``docs/export.md`` gives the measured gap.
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
from keyposes.exporters._pose import key_poses  # noqa: E402

CLIPS = walk_clips()


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: p.name)
def test_blender_imports_fbx_keys(path, tmp_path):
    motion = read_or_skip(path)
    first = 1 if motion.reference_frame == 0 else 0
    step = max(2, int(round(motion.fps / 8)))
    keys = np.unique(np.r_[first : motion.n_frames - 1 : step, motion.n_frames - 1])
    out = tmp_path / "keys.fbx"
    export(motion, keys, out)
    scene = be.import_fbx(out)
    # the rate: Blender's scene rate is fps / fps_base, set from the file
    assert scene.render.fps / scene.render.fps_base == pytest.approx(motion.fps, rel=1e-6)
    obj = be.armature(scene)
    rows = keys - keys[0]
    frames = be.fbx_key_frames(scene, rows * motion.frame_time)
    curves = be.action_fcurves(obj.animation_data.action)
    animated = {motion.skeleton.names[j] for j in range(motion.skeleton.n_joints) if motion.skeleton.channels[j]}
    assert {fc.data_path.split('"')[1] for fc in curves} == animated
    for fc in curves:
        co = np.array([k.co[0] for k in fc.keyframe_points])
        assert len(co) == len(keys), f"{fc.data_path}[{fc.array_index}] has {len(co)} keyframes for {len(keys)} keys"
        np.testing.assert_allclose(co, frames, atol=1e-3)
    # the poses at the keys, in cm (Blender's metres x 100): the file's
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, frames)
    kp = key_poses(motion, keys)
    orig = kp.positions_cm(kp.frame_rotations, kp.frame_translations)[rows]
    err = np.linalg.norm(played - orig, axis=-1).max()
    assert err < 0.01, f"Blender's key poses are {err:.4f} cm from the file's"
