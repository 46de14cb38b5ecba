"""The "Import key poses" operator: a keyposes ``.glb`` / ``.gltf`` / ``.usda`` into the scene,
playing at the clip's rate with Blender frame ``f`` showing file frame ``f``.

Blender's importers do not do this by themselves (Blender 5.0, measured): the glTF importer
places a key at ``time * scene fps`` whatever the file's rate, the USD importer places keys at
their time codes and leaves the scene at 24 fps (a 120 fps clip plays 5x slow), and the glTF
importer keeps only the values of a ``CUBICSPLINE`` sampler and gives the keys automatic
handles. So the operator

1. reads the file's ``keyposes`` record (:mod:`.keyfile`) and sets the scene's rate to the
   clip's (``render.fps / render.fps_base``) before importing;
2. runs Blender's importer, then moves every key to its file frame (``keys`` of the record,
   exact, not ``time * fps`` rounded through float32 seconds), and sets the scene's range to
   the keys;
3. for cubic glTF, writes each key's Bezier handles from the file's tangents: the importer maps
   a node's rotation ``q`` to the pose bone's ``r^-1 c q c^-1 r`` (``c`` the Y-up to Z-up turn,
   ``r`` the bone's rest rotation) and its translation ``t`` to ``R^-1 C (t - t_rest)``, both
   linear in the value, so a tangent maps by the same linear part; the handles sit at one third
   of each segment (:func:`.keyfile.bezier_handles`), which is the file's Hermite curve;
4. replaces the location and scale F-curves that hold one value at every key (USD's importer
   keys every joint's location and scale; the file animates the root's translation and the
   rotations) by that value on the pose bone, so the action holds what the file animates.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import StringProperty
from bpy_extras.io_utils import ImportHelper
from mathutils import Quaternion

from . import keyfile

_Y_UP_TO_Z_UP = Quaternion((1.0, 0.0, 0.0), np.pi / 2)


def _fcurves(action) -> list:
    layers = getattr(action, "layers", None)
    if layers:
        return [fc for layer in layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]
    return list(action.fcurves)


def _remove_fcurve(action, fc) -> None:
    layers = getattr(action, "layers", None)
    if layers:
        for layer in layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    if fc in bag.fcurves[:]:
                        bag.fcurves.remove(fc)
                        return
    action.fcurves.remove(fc)


def _bone_and_prop(fc) -> tuple[str | None, str]:
    path = fc.data_path
    if path.startswith('pose.bones["'):
        name = path[len('pose.bones["'):path.index('"]')]
        return bpy.utils.unescape_identifier(name), path.rsplit(".", 1)[-1]
    return None, path


def _retime(curves, frames) -> None:
    """Every curve's keys moved to ``frames`` (one per key), handles moved with them."""
    for fc in curves:
        points = fc.keyframe_points
        if len(points) != len(frames):
            raise RuntimeError(f"{fc.data_path}[{fc.array_index}] has {len(points)} keys for {len(frames)} key poses")
        for k, f in zip(points, frames, strict=True):
            shift = float(f) - k.co[0]
            k.co[0] += shift
            k.handle_left[0] += shift
            k.handle_right[0] += shift
        fc.update()


def _cubic_handles(obj, curves, kf: keyfile.KeyFile, frames) -> int:
    """Bezier handles from the file's tangents on every cubic curve; returns the curves set."""
    by_target = {}
    for fc in curves:
        bone, prop = _bone_and_prop(fc)
        by_target[(bone, prop, fc.array_index)] = fc
    frame_time = 1.0 / kf.fps
    done = 0
    for s in kf.samplers:
        if s.interpolation != "CUBICSPLINE" or s.node not in obj.data.bones:
            continue
        bone = obj.data.bones[s.node]
        rest = bone.matrix_local.to_quaternion()
        if s.path == "rotation":
            prop, n = "rotation_quaternion", 4

            def to_blender(v, rest=rest):  # x y z w (glTF) -> the pose bone's w x y z
                q = Quaternion((v[3], v[0], v[1], v[2]))
                m = rest.inverted() @ _Y_UP_TO_Z_UP @ q @ _Y_UP_TO_Z_UP.inverted() @ rest
                return np.array(tuple(m))
        elif s.path == "translation":
            prop, n = "location", 3
            lin = np.array(rest.inverted().to_matrix() @ _Y_UP_TO_Z_UP.to_matrix())

            def to_blender(v, lin=lin):
                return lin @ np.asarray(v)
        else:
            continue
        # tangents are linear in the value: map them by the linear part (a difference of images)
        zero = to_blender(np.zeros(n)) if s.path == "translation" else 0.0
        in_s = np.array([to_blender(a) - zero for a in s.in_tangents]) * frame_time
        out_s = np.array([to_blender(b) - zero for b in s.out_tangents]) * frame_time
        for c in range(n):
            fc = by_target.get((s.node, prop, c))
            if fc is None:
                continue
            points = fc.keyframe_points
            values = np.array([k.co[1] for k in points])
            left, right = keyfile.bezier_handles(frames, values, in_s[:, c], out_s[:, c])
            for k, hl, hr in zip(points, left, right, strict=True):
                k.interpolation = "BEZIER"
                k.handle_left_type = k.handle_right_type = "FREE"
                k.handle_left = tuple(hl)
                k.handle_right = tuple(hr)
            done += 1
    for fc in curves:
        fc.update()
    return done


def _drop_unanimated(obj, action, curves) -> int:
    """Location and scale curves with one value at every key: the value set on the pose bone
    as a static value and the curve removed (USD's importer keys every joint's location and
    scale; the file animates the root's translation and the rotations only)."""
    dropped = 0
    for fc in list(curves):
        bone, prop = _bone_and_prop(fc)
        if prop not in ("location", "scale") or bone not in obj.pose.bones:
            continue
        values = [k.co[1] for k in fc.keyframe_points]
        if max(values) - min(values) <= 1e-9 * max(1.0, abs(values[0])):
            getattr(obj.pose.bones[bone], prop)[fc.array_index] = values[0]
            _remove_fcurve(action, fc)
            dropped += 1
    return dropped


def import_key_file(context, path) -> tuple[object, keyfile.KeyFile]:
    """Import ``path`` into ``context.scene`` at the clip's rate; returns (armature, record).

    Raises
    ------
    keyfile.KeyFileError, RuntimeError
        One line naming the file.
    """
    kf = keyfile.read_key_file(path)
    scene = context.scene
    scene.render.fps, scene.render.fps_base = keyfile.scene_rate(kf.fps)
    before = set(bpy.data.objects)
    if kf.path.suffix.lower() in (".glb", ".gltf"):
        # the importer multiplies the time by fps * fps_base: a whole rate imports exactly
        # (the keys are moved to their file frames below in any case)
        bpy.ops.import_scene.gltf(filepath=str(kf.path))
    else:
        bpy.ops.wm.usd_import(filepath=str(kf.path))
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if len(new) != 1 or not new[0].animation_data or not new[0].animation_data.action:
        raise RuntimeError(f"{kf.path}: the importer made {len(new)} animated armatures, expected one")
    obj = new[0]
    action = obj.animation_data.action
    frames = np.asarray(kf.keys, dtype=np.float64)
    _retime(_fcurves(action), frames)
    cubic = _cubic_handles(obj, _fcurves(action), kf, frames) if kf.samplers else 0
    dropped = _drop_unanimated(obj, action, _fcurves(action))
    scene.frame_start, scene.frame_end = int(kf.keys[0]), int(kf.keys[-1])
    scene.frame_set(int(kf.keys[0]))
    action["keyposes"] = {"source_file": str(kf.path), "fps": kf.fps, "keys": list(kf.keys),
                          "interpolation": kf.interpolation, "cubic_curves": cubic, "dropped_curves": dropped}
    return obj, kf


class KEYPOSES_OT_import(bpy.types.Operator, ImportHelper):
    """Import a keyposes export with the scene at the clip's rate, Blender frame f = file frame f"""

    bl_idname = "keyposes.import_key_poses"
    bl_label = "Import key poses"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb;*.gltf;*.usda;*.usdc;*.usdz", options={"HIDDEN"})  # type: ignore[valid-type]

    def execute(self, context):
        try:
            obj, kf = import_key_file(context, self.filepath)
        except (keyfile.KeyFileError, RuntimeError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(kf.keys)} key poses at {kf.fps:g} fps into '{obj.name}', "
                              f"frames {kf.keys[0]}..{kf.keys[-1]} (file frames)")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(KEYPOSES_OT_import.bl_idname, text="keyposes key poses (.glb/.usda)")


__all__ = ["KEYPOSES_OT_import", "import_key_file", "menu_import"]
