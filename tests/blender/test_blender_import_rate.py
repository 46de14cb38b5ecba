"""The clip's rate in Blender: what its own importers do with and without the scene rate set
first, and the add-on's "Import key poses" operator (frame f of Blender = file frame f).

Runs where ``bpy`` is installed (the Blender venv of ``.ci/run``). The clip is the bundled
120 fps CMU walk; its keys are irregular (so a wrong rate cannot land them right by chance).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import REPO, SAMPLE

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_eval as be  # noqa: E402

import keyposes  # noqa: E402
from keyposes.exporters import export, played_positions  # noqa: E402
from keyposes.exporters._pose import key_poses  # noqa: E402
from keyposes.kinematics import joint_positions  # noqa: E402

KEYS = np.array([1, 23, 40, 81, 97, 150, 203, 260, 301, 343])


@pytest.fixture(scope="module")
def motion():
    return keyposes.read(SAMPLE)


def _key_frames(obj):
    return {tuple(round(k.co[0], 6) for k in fc.keyframe_points) for fc in be.action_fcurves(obj.animation_data.action)}


def _file_pose_cm(motion, frames):
    """keyposes' joint positions (cm) of the file's own frames."""
    return joint_positions(motion)[np.asarray(frames)] * motion.cm_per_unit


@pytest.mark.parametrize("set_rate", [False, True], ids=["scene-24fps", "scene-rate-set"])
def test_blender_importers_and_the_scene_rate(motion, tmp_path, set_rate):
    """What a user gets from Blender's own importers (docs/export.md says what to set)."""
    rows = KEYS - KEYS[0]
    glb, usd = tmp_path / "k.glb", tmp_path / "k.usda"
    export(motion, KEYS, glb)
    export(motion, KEYS, usd)
    for path in (glb, usd):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # keeps the add-on enabled
        scene = bpy.context.scene
        assert scene.render.fps == 24
        if set_rate:
            scene.render.fps = 120
        if path is glb:
            bpy.ops.import_scene.gltf(filepath=str(path))
        else:
            bpy.ops.wm.usd_import(filepath=str(path))
        frames = _key_frames(be.armature(scene))
        assert len(frames) == 1
        (got,) = frames
        if path is usd:
            # keys at the time codes either way; the scene rate is left as it was
            np.testing.assert_allclose(got, rows, atol=1e-6)
            assert scene.render.fps == (120 if set_rate else 24)
        else:
            # keys at time (s) x scene rate: 5x too close together at the default 24 fps
            rate = 120 if set_rate else 24
            np.testing.assert_allclose(got, rows * motion.frame_time * rate, atol=1e-3)
            if not set_rate:
                assert abs(got[-1] - rows[-1]) > 100


@pytest.mark.parametrize("suffix", [".usda", ".glb"])
def test_import_operator_frame_f_is_file_frame_f(blender_addon, motion, tmp_path, suffix):
    path = tmp_path / f"walk{suffix}"
    export(motion, KEYS, path)
    bpy.ops.wm.read_homefile(use_empty=True)  # a default scene: 24 fps
    assert bpy.context.scene.render.fps == 24
    assert bpy.ops.keyposes.import_key_poses(filepath=str(path)) == {"FINISHED"}
    scene = bpy.context.scene
    assert scene.render.fps / scene.render.fps_base == pytest.approx(motion.fps, rel=1e-6)  # fps_base is float32
    assert (scene.frame_start, scene.frame_end) == (KEYS[0], KEYS[-1])
    obj = be.armature(scene)
    assert _key_frames(obj) == {tuple(float(k) for k in KEYS)}
    # only what the file animates: 4 rotation curves per joint and the root's translation
    curves = be.action_fcurves(obj.animation_data.action)
    assert len(curves) == 4 * motion.skeleton.n_joints + 3
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, KEYS.astype(float))
    err = np.linalg.norm(played - _file_pose_cm(motion, KEYS), axis=-1)
    assert err.max() < 0.01, f"Blender frame f differs from file frame f by {err.max():.4f} cm at a key"
    assert len(set(obj.data.bones.keys())) == motion.skeleton.n_joints + (
        len(motion.skeleton.end_sites) if suffix == ".glb" else 0
    )


def test_import_operator_plays_cubic_with_the_file_tangents(blender_addon, motion, tmp_path):
    path = tmp_path / "walk_cubic.glb"
    export(motion, KEYS, path, interpolation="cubic")
    bpy.ops.wm.read_homefile(use_empty=True)
    assert bpy.ops.keyposes.import_key_poses(filepath=str(path)) == {"FINISHED"}
    obj = be.armature(bpy.context.scene)
    points = [k for fc in be.action_fcurves(obj.animation_data.action) for k in fc.keyframe_points]
    assert {k.interpolation for k in points} == {"BEZIER"}
    span = np.arange(KEYS[0], KEYS[-1] + 1)
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, span.astype(float))
    want = played_positions(key_poses(motion, KEYS), "cubic")  # the glTF Hermite curve of the file
    err = np.linalg.norm(played - want, axis=-1)
    assert err.max() < 0.01, f"Blender plays the cubic file {err.max():.4f} cm away from its Hermite curve"
    # and it is not what Blender's importer alone plays (automatic handles)
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.context.scene.render.fps = 120
    bpy.ops.import_scene.gltf(filepath=str(path))
    plain = be.world_heads_yup_cm(
        be.armature(bpy.context.scene), motion.skeleton.names, (span - KEYS[0]) * motion.frame_time * 120
    )
    assert np.linalg.norm(plain - want, axis=-1).max() > 0.5


def test_import_operator_refuses_other_files(blender_addon, tmp_path):
    bad = tmp_path / "not_keys.usda"
    bad.write_text("#usda 1.0\n")
    bpy.ops.wm.read_homefile(use_empty=True)
    with pytest.raises(RuntimeError, match=r"not_keys.usda: not a keyposes export"):
        bpy.ops.keyposes.import_key_poses(filepath=str(bad))
    with pytest.raises(RuntimeError, match=r"unknown key pose file type '.fbx'"):
        bpy.ops.keyposes.import_key_poses(filepath=str(tmp_path / "a.fbx"))
