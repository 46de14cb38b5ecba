"""A cm budget holds where the keys are played: ``--target blender`` keys (the exact optimum of the
nlerp rebuild) imported into Blender, the armature evaluated at every frame, every joint within
the budget to 0.001 cm."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import REPO, SHARED_DATA

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_eval as be  # noqa: E402

import keyposes  # noqa: E402
from keyposes.exporters import export, rebuild_for  # noqa: E402
from keyposes.exporters._pose import key_poses  # noqa: E402

CASES = [
    (REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh", 1.0),
    (REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh", 2.0),
    (SHARED_DATA / "cmu" / "05_02.bvh", 2.0),
    (SHARED_DATA / "cmu" / "05_02.bvh", 5.0),
]


@pytest.mark.parametrize(("path", "budget"), CASES, ids=lambda v: getattr(v, "stem", str(v)))
def test_blender_plays_a_blender_target_within_its_budget(path, budget, tmp_path):
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    motion = keyposes.read(path)
    settings = keyposes.Settings(
        method="optimal", budget=keyposes.Budget(max_error=budget), rebuild=rebuild_for("blender")
    )
    keys = keyposes.extract(motion, settings).keys
    out = tmp_path / "keys.glb"
    fields = export(motion, keys, out, target="blender")
    assert fields["played_position_max_cm"] <= budget + 1e-9
    scene = be.import_gltf(out)
    obj = be.armature(scene)
    rows = keys - keys[0]
    span_frames = np.arange(rows[-1] + 1) * motion.frame_time * scene.render.fps
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, span_frames)
    kp = key_poses(motion, keys)
    original = kp.positions_cm(kp.frame_rotations, kp.frame_translations)
    worst = float(np.linalg.norm(played - original, axis=-1).max())
    assert worst <= budget + 1e-3, f"Blender plays {worst:.4f} cm for a {budget} cm budget"
