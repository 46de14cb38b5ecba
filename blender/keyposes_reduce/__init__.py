"""Reduce to key poses: a Blender extension (4.2+) from the keyposes project.

Samples the active armature's action at every frame, picks key poses with the NumPy
selectors of :mod:`.reduce` (the keyposes library's definitions, run on the poses Blender
evaluates), and writes a *new* action holding only those poses, every animated channel keyed
at the same frames, linear or Bezier. The error reached is shown and stored on the new action
(``action["keyposes"]``): the largest joint distance in cm between the original and the slerp
rebuild from the keys (keyposes' ``position_max_cm``), and the same for the new action as
Blender plays it (which for Euler or Bezier curves is not a slerp).
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from . import reduce
from .import_keys import KEYPOSES_OT_import, menu_import

_METHOD_ITEMS = [
    ("optimal", "Optimal", "Fewest squared joint-position error of the linear rebuild (exact dynamic programme)"),
    ("greedy", "Greedy", "Split at the worst frame until the budget is met (fast on long actions)"),
    ("uniform", "Uniform", "Evenly spaced key poses"),
]


def _fcurves(action) -> list:
    layers = getattr(action, "layers", None)
    if layers:
        return [fc for layer in layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]
    return list(action.fcurves)


def _new_fcurve(action, obj, data_path, index, group):
    if hasattr(action, "fcurve_ensure_for_datablock"):  # Blender 4.4+: layered actions
        return action.fcurve_ensure_for_datablock(obj, data_path, index=index, group_name=group or "")
    return action.fcurves.new(data_path, index=index, action_group=group or "")


def _bone_order(arm) -> list:
    """Bones with every parent before its children."""
    order, todo = [], [b for b in arm.data.bones if b.parent is None]
    while todo:
        b = todo.pop(0)
        order.append(b)
        todo.extend(b.children)
    return order


def sample_action(context, obj, frames):
    """Pose-bone channels and heads at every frame.

    Returns
    -------
    names : list of str
    parents : ndarray of shape (n_bones,)
    rest_local : ndarray of shape (n_bones, 4, 4)
    rotations : ndarray of shape (n_frames, n_bones, 4), sign-continuous
    locations, scales : ndarray of shape (n_frames, n_bones, 3)
    heads : ndarray of shape (n_frames, n_bones, 3)
        Armature space, Blender units.
    """
    scene = context.scene
    bones = _bone_order(obj)
    names = [b.name for b in bones]
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in bones])
    rest = np.array([np.array(b.matrix_local) for b in bones])
    rest_local = np.array([rest[i] if p < 0 else np.linalg.inv(rest[p]) @ rest[i] for i, p in enumerate(parents)])
    pbones = [obj.pose.bones[n] for n in names]
    n, nb = len(frames), len(bones)
    rot, loc, scl, heads = np.empty((n, nb, 4)), np.empty((n, nb, 3)), np.empty((n, nb, 3)), np.empty((n, nb, 3))
    for f, frame in enumerate(frames):
        scene.frame_set(int(frame))
        for b, pb in enumerate(pbones):
            t, q, s = pb.matrix_basis.decompose()
            rot[f, b] = tuple(q)
            loc[f, b] = tuple(t)
            scl[f, b] = tuple(s)
            heads[f, b] = tuple(pb.head)
    dots = np.sum(rot[1:] * rot[:-1], axis=-1)
    flips = np.cumsum(dots < 0, axis=0) % 2
    rot[1:] *= (1.0 - 2.0 * flips)[..., None]
    return names, parents, rest_local, rot, loc, scl, heads


def cm_per_unit(context, obj) -> float:
    """Centimetres per armature-space unit (scene unit scale and the object's scale)."""
    return 100.0 * context.scene.unit_settings.scale_length * float(obj.matrix_world.to_scale()[0])


def choose_keys(method, heads_cm, joints, rebuild_cm, *, n_keys=None, max_error_cm=None):
    """Keys (rows) by ``method``, for a count or the fewest within a cm budget."""
    X = reduce.positions_features(heads_cm[:, joints])
    n = X.shape[0]
    if method == "optimal":
        layers = reduce.OptimalLayers(X)
        select = layers.keys
    elif method == "greedy":
        def select(k):
            return reduce.greedy_keys(X, k)
    elif method == "uniform":
        def select(k):
            return reduce.uniform_keys(n, k)
    else:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(reduce.METHODS)}")
    if max_error_cm is None:
        return select(n_keys)

    def error(keys):
        return reduce.max_error_cm(heads_cm[:, joints], rebuild_cm(keys)[:, joints])[0]

    return reduce.fewest_keys(select, error, max_error_cm, n_max=n)


def write_key_action(obj, source, frames, name, interpolation):
    """A new action with every F-curve of ``source`` keyed at ``frames`` only."""
    action = bpy.data.actions.new(name)
    obj.animation_data.action = action
    ipo = "LINEAR" if interpolation == "LINEAR" else "BEZIER"
    for fc in _fcurves(source):
        group = fc.group.name if fc.group else None
        values = [fc.evaluate(float(f)) for f in frames]
        new = _new_fcurve(action, obj, fc.data_path, fc.array_index, group)
        new.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2] = frames
        co[1::2] = values
        new.keyframe_points.foreach_set("co", co.tolist())
        for k in new.keyframe_points:
            k.interpolation = ipo
            if ipo == "BEZIER":
                k.handle_left_type = k.handle_right_type = "AUTO_CLAMPED"
        new.update()
    return action


class KEYPOSES_OT_reduce(bpy.types.Operator):
    """Write a new action that holds only the key poses of the active armature's action"""

    bl_idname = "keyposes.reduce_to_key_poses"
    bl_label = "Reduce to key poses"
    bl_options = {"REGISTER", "UNDO"}

    budget: EnumProperty(  # type: ignore[valid-type]
        name="Budget",
        items=[("ERROR", "Error (cm)", "The fewest key poses whose largest joint error stays within the budget"),
               ("COUNT", "Key count", "This many key poses")],
        default="ERROR",
    )
    max_error_cm: FloatProperty(name="Max error (cm)", default=2.0, min=0.001, soft_max=50.0)  # type: ignore[valid-type]
    n_keys: IntProperty(name="Key poses", default=20, min=2)  # type: ignore[valid-type]
    method: EnumProperty(name="Method", items=_METHOD_ITEMS, default="optimal")  # type: ignore[valid-type]
    exclude: StringProperty(  # type: ignore[valid-type]
        name="Leave out", default="",
        description="Bones (comma-separated) whose error does not count (their channels still get the key poses)",
    )
    interpolation: EnumProperty(  # type: ignore[valid-type]
        name="Result", items=[("LINEAR", "Linear", "Linear keys"), ("BEZIER", "Bezier", "Auto-clamped Bezier keys")],
        default="LINEAR",
    )
    frame_start: IntProperty(name="First frame", default=0, description="0: the action's first frame")  # type: ignore[valid-type]
    frame_end: IntProperty(name="Last frame", default=0, description="0: the action's last frame")  # type: ignore[valid-type]

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "ARMATURE" and obj.animation_data and obj.animation_data.action

    def execute(self, context):
        obj = context.active_object
        source = obj.animation_data.action
        lo, hi = (int(round(x)) for x in source.frame_range)
        lo = self.frame_start or lo
        hi = self.frame_end or hi
        if hi - lo < 1:
            self.report({"ERROR"}, f"the frame range {lo}..{hi} holds fewer than 2 frames")
            return {"CANCELLED"}
        frames = np.arange(lo, hi + 1)
        names, parents, rest_local, rot, loc, scl, heads = sample_action(context, obj, frames)
        cm = cm_per_unit(context, obj)
        heads_cm = heads * cm
        left_out = {s.strip() for s in self.exclude.split(",") if s.strip()}
        unknown = sorted(left_out - set(names))
        if unknown:
            self.report({"ERROR"}, f"no bone named {', '.join(unknown)} in {obj.name}")
            return {"CANCELLED"}
        joints = np.array([i for i, nm in enumerate(names) if nm not in left_out])
        if joints.size == 0:
            self.report({"ERROR"}, "every bone is left out: nothing to measure")
            return {"CANCELLED"}

        def rebuild_cm(keys):
            q = reduce.slerp_rebuild(rot, keys, "rotation")
            t = reduce.slerp_rebuild(loc, keys, "linear")
            s = reduce.slerp_rebuild(scl, keys, "linear")
            return reduce.forward_kinematics(rest_local, parents, q, t, s) * cm

        try:
            if self.budget == "COUNT":
                keys = choose_keys(self.method, heads_cm, joints, rebuild_cm, n_keys=min(self.n_keys, len(frames)))
            else:
                keys = choose_keys(self.method, heads_cm, joints, rebuild_cm, max_error_cm=self.max_error_cm)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        err, mean = reduce.max_error_cm(heads_cm[:, joints], rebuild_cm(keys)[:, joints])
        key_frames = frames[keys]
        action = write_key_action(obj, source, key_frames, f"{source.name}_keys", self.interpolation)
        played = np.empty_like(heads)
        pbones = [obj.pose.bones[n] for n in names]
        for f, frame in enumerate(frames):
            context.scene.frame_set(int(frame))
            played[f] = [tuple(pb.head) for pb in pbones]
        played_err, _ = reduce.max_error_cm(heads_cm[:, joints], played[:, joints] * cm)
        action["keyposes"] = {
            "source_action": source.name,
            "method": self.method,
            "budget": self.budget,
            "frames": [int(f) for f in key_frames],
            "n_keys": int(len(keys)),
            "n_frames": int(len(frames)),
            "error_cm": err,
            "mean_error_cm": mean,
            "played_error_cm": played_err,
            "interpolation": self.interpolation,
            "left_out": sorted(left_out),
        }
        self.report({"INFO"}, f"{len(keys)} key poses of {len(frames)} frames: {err:.2f} cm max "
                              f"(slerp rebuild), {played_err:.2f} cm as Blender plays '{action.name}'")
        return {"FINISHED"}


class KEYPOSES_PT_panel(bpy.types.Panel):
    bl_label = "Key poses"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Key poses"

    def draw(self, context):
        layout = self.layout
        layout.operator(KEYPOSES_OT_reduce.bl_idname)
        layout.operator(KEYPOSES_OT_import.bl_idname)
        obj = context.active_object
        action = obj.animation_data.action if obj and obj.animation_data else None
        info = action.get("keyposes") if action else None
        if info:
            layout.label(text=f"{info['n_keys']} keys of {info['n_frames']} frames")
            layout.label(text=f"max error {info['error_cm']:.2f} cm (played {info['played_error_cm']:.2f} cm)")


_CLASSES = (KEYPOSES_OT_reduce, KEYPOSES_OT_import, KEYPOSES_PT_panel)


def register():
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
