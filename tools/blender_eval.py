"""Import keyposes' exports into Blender (``bpy``, headless) and read back what Blender plays.

Used by ``tests/blender/test_export_blender.py``, ``tests/blender/test_blender_addon.py``,
``tests/export/test_export_fbx_blender.py``, ``benchmarks/export_blender.py``, ``benchmarks/export_fbx.py``
and ``tools/render_blender_keys.py``; runs only where ``bpy`` is installed (the Blender venv of
``.ci/run``).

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
* The FBX importer sets the scene's rate from the file (``render.fps`` = the rate rounded,
  ``fps_base`` = that / the rate) and places a key at ``1 + seconds * render.fps`` (the rounded
  rate: a 120.00048 fps clip's keys land within 0.002 frames of ``1 + frame``). It converts
  FBX centimetres to metres and Y-up to Z-up on the armature object, and writes quaternion
  F-curves keyed at the union of each node's Euler-curve key times.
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
    "import_fbx",
    "import_bvh",
    "fbx_key_frames",
    "action_fcurves",
    "armature",
    "world_heads_yup_cm",
]


def fresh_scene(fps: float):
    """An empty scene at ``round(fps)`` frames per second (``fps_base`` 1)."""
    import bpy

    # the factory startup scene, keeping the preferences (an enabled extension stays enabled)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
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


def import_fbx(path):
    """Import an FBX file into an empty scene with Blender's importer (it sets the rate); returns the scene."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    if bpy.ops.import_scene.fbx(filepath=str(path)) != {"FINISHED"}:
        raise RuntimeError(f"Blender's FBX importer did not read {path}")
    return bpy.context.scene


def import_bvh(path, mode: str = "QUATERNION"):
    """Blender's own BVH import of ``path`` into a new scene (the preferences, and an enabled
    extension, stay), in metres (the BVH units times keyposes' detected unit), with
    ``rotate_mode`` ``mode`` and the file's rate and length.

    Returns
    -------
    motion : keyposes.Motion
        The file as keyposes reads it.
    obj : bpy.types.Object
        The armature.
    action : bpy.types.Action
        Its action (BVH frame ``f`` is Blender frame ``f + 1``).
    """
    import bpy

    import keyposes

    motion = keyposes.read(path)
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_anim.bvh(
        filepath=str(path),
        global_scale=motion.cm_per_unit / 100.0,
        rotate_mode=mode,
        update_scene_fps=True,
        update_scene_duration=True,
    )
    obj = bpy.context.active_object
    return motion, obj, obj.animation_data.action


def fbx_key_frames(scene, seconds) -> np.ndarray:
    """The Blender frames where the FBX importer puts keys at ``seconds`` from the take's start."""
    return 1.0 + np.asarray(seconds, dtype=np.float64) * scene.render.fps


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
