"""Import keyposes' exports into Blender (``bpy``, headless) and read back what Blender plays.

Used by ``tests/blender/test_export_blender.py``, ``tests/blender/test_blender_addon.py``,
``benchmarks/export_blender.py`` and ``tools/render_blender_keys.py``; runs only where ``bpy`` is
installed (the Blender venv of ``.ci/run``).

Blender facts these helpers account for (Blender 5.0.1, measured):

* The glTF importer places a key at ``time * scene.render.fps * scene.render.fps_base`` and
  never sets the scene's rate, so the rate must be set *before* importing: from
  ``scenes[0].extras.keyposes.fps`` of the file.
* The USD importer places a key at its time code (frames from the first key here) and leaves
  the scene's rate as it was: set it to the stage's ``timeCodesPerSecond``.
* Both write one F-curve per quaternion / location component with ``LINEAR`` keys; Blender
  evaluates a rotation from linearly blended quaternion components, normalised (nlerp), not by
  slerp. The glTF importer reads only the values of a ``CUBICSPLINE`` sampler and sets
  automatic Bezier handles, ignoring the file's tangents.
* Blender is Z-up: a glTF / Y-up point ``(x, y, z)`` is Blender's ``(x, -z, y)``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "fresh_scene",
    "gltf_meta",
    "import_gltf",
    "import_usd",
    "action_fcurves",
    "armature",
    "world_heads_yup_cm",
]


def fresh_scene(fps: float):
    """An empty scene at ``round(fps)`` frames per second (``fps_base`` 1)."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = int(round(fps))
    scene.render.fps_base = 1.0
    return scene


def gltf_meta(path) -> dict:
    """``scenes[0].extras.keyposes`` of a ``.glb`` / ``.gltf`` written by keyposes."""
    import pygltflib

    return pygltflib.GLTF2().load(str(path)).scenes[0].extras["keyposes"]


def import_gltf(path):
    """Import a keyposes glTF into a fresh scene whose rate is the clip's; returns the scene."""
    import bpy

    scene = fresh_scene(gltf_meta(path)["fps"])
    bpy.ops.import_scene.gltf(filepath=str(path))
    return scene


def import_usd(path, fps: float):
    """Import a keyposes USD stage into a fresh scene at ``fps``; returns the scene."""
    import bpy

    scene = fresh_scene(fps)
    bpy.ops.wm.usd_import(filepath=str(path))
    return scene


def armature(scene=None):
    """The (only) armature object of the scene."""
    import bpy

    objs = [o for o in (scene or bpy.context.scene).objects if o.type == "ARMATURE"]
    if len(objs) != 1:
        raise RuntimeError(f"expected one armature, found {len(objs)}")
    return objs[0]


def action_fcurves(action) -> list:
    """Every F-curve of an action (layered actions of Blender 4.4+, or the legacy list)."""
    layers = getattr(action, "layers", None)
    if layers:
        return [fc for layer in layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]
    return list(action.fcurves)


def world_heads_yup_cm(obj, bone_names, frames) -> np.ndarray:
    """World positions of the bones' heads at (possibly fractional) Blender frames.

    Parameters
    ----------
    obj : bpy.types.Object
        The armature.
    bone_names : sequence of str
    frames : sequence of float
        Blender frames; a fraction is evaluated as a subframe.

    Returns
    -------
    ndarray of shape (n_frames, n_bones, 3)
        Centimetres, in Y-up axes (Blender's Z-up turned back), as keyposes measures.
    """
    import bpy

    scene = bpy.context.scene
    bones = [obj.pose.bones[n] for n in bone_names]
    out = np.empty((len(frames), len(bones), 3))
    for i, f in enumerate(frames):
        whole = math.floor(f + 1e-9)
        scene.frame_set(int(whole), subframe=float(max(f - whole, 0.0)))
        mw = obj.matrix_world
        heads = np.array([tuple(mw @ b.head) for b in bones])
        out[i] = np.stack([heads[:, 0], heads[:, 2], -heads[:, 1]], axis=1) * 100.0
    return out
