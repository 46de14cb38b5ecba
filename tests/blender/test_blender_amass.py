"""Blender reads the glTF keys of an AMASS clip standing up: its key poses are the clip's
joint positions turned from Z up to y up (run in the Blender venv, as the other Blender tests)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import REPO

from builders import write_amass, write_body_model

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_eval as be  # noqa: E402

import keyposes  # noqa: E402
from keyposes import body as geometry  # noqa: E402
from keyposes.exporters import export  # noqa: E402
from keyposes.kinematics import joint_positions  # noqa: E402


@pytest.mark.parametrize("layout", ["SMPL+H", "SMPL-X"])
def test_blender_imports_the_gltf_keys_of_an_amass_clip_upright(layout, tmp_path):
    write_amass(tmp_path / "m.npz", layout, n_frames=60)
    write_body_model(tmp_path / "model.npz", layout)
    motion = keyposes.read(tmp_path / "m.npz", body_model=tmp_path / "model.npz")
    keys = np.array([0, 12, 30, 47, 59])
    out = tmp_path / "keys.glb"
    export(motion, keys, out)
    scene = be.import_gltf(out)
    obj = be.armature(scene)
    frames = (keys - keys[0]) * motion.frame_time * scene.render.fps
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, frames)
    want = geometry.y_up(joint_positions(motion)[keys], 2) * motion.cm_per_unit
    err = np.linalg.norm(played - want, axis=-1).max()
    assert err < 0.01, f"Blender's key poses differ from the clip's, turned y up, by {err:.4f} cm"
