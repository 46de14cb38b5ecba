"""Blender's own FBX import (``bpy``, headless) as the reference for keyposes' FBX reader.

Used by ``tests/blender/test_fbx_blender_reference.py`` and ``benchmarks/read_fbx.py``; runs
only where ``bpy`` is installed (the Blender venv of ``.ci/run``).

Blender facts these helpers account for (Blender 5.0.1, FBX add-on 5.14.0, measured):

* Its importer reads binary FBX 7.1 and newer only (no ASCII, no FBX 6 or 5), and plays every
  key linearly: it reads key times and values, not FBX's interpolation modes or tangents
  (``import_fbx.py``: "linear interpolation is assumed"), so cubic and constant (stepped) keys
  between frames are not what FBX plays. (The Maya stepped-key file, re-encoded as binary for
  it, came out 1.26 cm from FBX's playback.)
* It places a key at ``time * scene.render.fps + anim_offset`` with the scene's *rounded*
  rate (``round(120.00048)`` = 120): a sample at ``t`` seconds is Blender frame
  ``t * scene.render.fps`` with ``anim_offset=0``.
* It converts the file's axes to Blender's (Z up, -Y front) and its unit to metres;
  keyposes' reader gives Y up, Z front, in file units. :func:`world_heads_yup_cm` of
  ``tools/blender_eval.py`` turns Blender's back.
* Blender 5.0.1's light import sets ``cycles.cast_shadow``, which its Cycles settings no
  longer have, and the import fails on any file with a light (``AttributeError``).
  :func:`import_fbx` makes that one step tolerate it (the light keeps Blender's defaults;
  no light moves a bone).
"""

from __future__ import annotations

import numpy as np

__all__ = ["import_fbx", "export_bvh_as_fbx", "armatures", "world_positions_yup_cm"]


def _tolerate_light_bug() -> None:
    import bpy
    from io_scene_fbx import import_fbx as imp

    if getattr(imp.blen_read_light, "_keyposes_patched", False):
        return
    original = imp.blen_read_light

    def blen_read_light(fbx_tmpl, fbx_obj, settings):
        try:
            return original(fbx_tmpl, fbx_obj, settings)
        except AttributeError:  # lamp.cycles.cast_shadow (Blender 5.0.1)
            name = imp.elem_name_ensure_class(fbx_obj, b"NodeAttribute")
            return bpy.data.lights.new(name=name, type="POINT")

    blen_read_light._keyposes_patched = True  # type: ignore[attr-defined]
    imp.blen_read_light = blen_read_light


def import_fbx(path):
    """Import ``path`` into an empty scene with the importer's defaults, except
    ``anim_offset=0`` (no frame added to the file's times). Returns the scene."""
    import bpy  # noqa: I001 (first: it puts Blender's own modules, addon_utils, on the path)
    import addon_utils

    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("io_scene_fbx", default_set=True)
    _tolerate_light_bug()
    result = bpy.ops.import_scene.fbx(filepath=str(path), anim_offset=0.0)
    if "FINISHED" not in result:
        raise RuntimeError(f"Blender did not import {path}: {result}")
    return bpy.context.scene


def export_bvh_as_fbx(bvh, out, *, scale: float, axis_up: str = "Y"):
    """Blender's FBX of a BVH clip: imported at its own rate and ``scale`` metres per BVH unit,
    exported armature-only, baked on every frame (no simplification), ``axis_up`` ``"Y"``
    (FBX's usual axes) or ``"Z"`` (forward +Y). Returns ``out``."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(
        filepath=str(bvh), global_scale=scale, update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE"
    )
    forward = "-Z" if axis_up == "Y" else "Y"
    result = bpy.ops.export_scene.fbx(
        filepath=str(out),
        object_types={"ARMATURE"},
        bake_anim=True,
        bake_anim_simplify_factor=0.0,
        axis_up=axis_up,
        axis_forward=forward,
    )
    if "FINISHED" not in result:
        raise RuntimeError(f"Blender did not export {out}: {result}")
    return out


def armatures(scene) -> list:
    return [o for o in scene.objects if o.type == "ARMATURE"]


def world_positions_yup_cm(scene, names, times) -> np.ndarray:
    """World positions of the named bones (in whichever armature holds them) at ``times`` s.

    Returns
    -------
    ndarray of shape (n_times, len(names), 3)
        Centimetres, Y up (Blender's Z up turned back), NaN for a name no armature holds.
    """
    import math

    owners = {}
    for arm in armatures(scene):
        for b in arm.pose.bones:
            owners.setdefault(b.name, (arm, b))
    out = np.full((len(times), len(names), 3), np.nan)
    fps = scene.render.fps
    for i, t in enumerate(times):
        f = float(t) * fps
        whole = math.floor(f + 1e-9)
        scene.frame_set(int(whole), subframe=float(max(f - whole, 0.0)))
        for k, n in enumerate(names):
            if n not in owners:
                continue
            arm, b = owners[n]
            h = arm.matrix_world @ b.head
            out[i, k] = (h[0] * 100.0, h[2] * 100.0, -h[1] * 100.0)
    return out
