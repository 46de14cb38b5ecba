"""Reduce to key poses: a Blender extension (4.2+) from the keyposes project.

Samples the active armature's action at every frame, makes the rotation channels continuous
(the library's Euler filter and quaternion sign continuity), picks key poses, and writes a
*new* action holding only those poses, every animated channel keyed at the same frames, linear
or Bezier. The budget is met where the keys are played: the keys are chosen on an exact NumPy
model of what Blender plays (:func:`.played.played_heads`: nlerp for quaternion curves, Euler
blending for Euler curves, the Bezier handles written), and the new action is then evaluated
by Blender at every frame; where that is over the budget the search is run again with a
tighter one, and the operator never reports success over budget. The result is stored on the
new action (``action["keyposes"]``).

``exact`` is the library's exact centimetre optimum (``keyposes.selection.optimal.positions``):
it needs keyposes installed in Blender's Python (see ``docs/export.md``). Also the operator
"Import key poses" (:mod:`.import_keys`).
"""

from __future__ import annotations

import sys

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import constraints, keyfile, played, reduce
from .import_keys import KEYPOSES_OT_import, menu_import

_METHOD_ITEMS = [
    ("optimal", "Optimal", "Fewest squared joint-position error of the linear rebuild (exact dynamic programme), "
                           "the count searched for the budget"),
    ("exact", "Exact cm optimum", "The fewest key poses with every joint within the budget, proved "
                                  "(the keyposes library's; needs keyposes in Blender's Python)"),
    ("greedy", "Greedy", "Split at the worst frame until the budget is met (fast on long actions)"),
    ("uniform", "Uniform", "Evenly spaced key poses"),
]
#: Tighter searches tried when Blender plays the result over the budget (the model of what it
#: plays is exact to rounding, so this is for what the model cannot see: constraints, drivers).
MAX_RETRIES = 8
#: Budgets (times the one asked) of the library's exact optimum tried before the repair.
EXACT_FACTORS_LINEAR = (1.0, 0.9)
EXACT_FACTORS_BEZIER = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0)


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


def _target(fc):
    """(bone name, property) of a pose-bone F-curve, else (None, data path)."""
    path = fc.data_path
    if path.startswith('pose.bones["'):
        return bpy.utils.unescape_identifier(path[len('pose.bones["'):path.index('"]')]), path.rsplit(".", 1)[-1]
    return None, path


def sample_action(context, obj, source, frames):
    """Pose-bone channels (made continuous) and heads at every frame.

    Returns
    -------
    names : list of str
    parents : ndarray of shape (n_bones,)
    rest_local : ndarray of shape (n_bones, 4, 4)
    channels : played.Channels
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
    modes = [pb.rotation_mode for pb in pbones]
    animated: dict[tuple[str, str], set] = {}
    for fc in _fcurves(source):
        bone, prop = _target(fc)
        animated.setdefault((bone, prop), set()).add(fc.array_index)
    full = np.array([len(animated.get((n, "rotation_quaternion" if m == "QUATERNION" else "rotation_euler"), ()))
                     == (4 if m == "QUATERNION" else 3) for n, m in zip(names, modes, strict=True)])
    n, nb = len(frames), len(bones)
    quat, eul = np.empty((n, nb, 4)), np.empty((n, nb, 3))
    loc, scl, heads = np.empty((n, nb, 3)), np.empty((n, nb, 3)), np.empty((n, nb, 3))
    for f, frame in enumerate(frames):
        scene.frame_set(int(frame))
        for b, pb in enumerate(pbones):
            quat[f, b] = tuple(pb.rotation_quaternion)
            eul[f, b] = tuple(pb.rotation_euler)
            loc[f, b] = tuple(pb.location)
            scl[f, b] = tuple(pb.scale)
            heads[f, b] = tuple(pb.head)
    channels = played.Channels(modes, loc, scl, quat, eul, full)
    return names, parents, rest_local, channels, heads


def cm_per_unit(context, obj) -> float:
    """Centimetres per armature-space unit (scene unit scale and the object's scale)."""
    return 100.0 * context.scene.unit_settings.scale_length * float(obj.matrix_world.to_scale()[0])


def _candidates(method, heads_cm, joints, rules: constraints.Rules):
    """Keys by count for ``method`` (rows), holding the rules' forced rows and spacing."""
    X = reduce.positions_features(heads_cm[:, joints])
    n = X.shape[0]
    kw = {"min_spacing": rules.min_spacing, "forced": rules.forced}
    if method == "optimal":
        return reduce.OptimalLayers(X, **kw).keys
    if method == "greedy":
        return lambda k: reduce.greedy_keys(X, k, **kw)
    if method == "uniform":
        return lambda k: reduce.uniform_keys(n, k, **kw)
    raise ValueError(f"unknown method {method!r}; choose one of {', '.join(reduce.METHODS)}")


def library_exact(names, parents, rest_local, ch: played.Channels, heads_cm, cm, joints):
    """A function ``(budget, cubic=False, rules=None, frame_scale=1.0) -> keys``: the keyposes
    library's exact cm optimum on these bones (``cubic``: its fewest cubic keys, None where the
    library has no cubic optimum), holding the forced rows and spacing of ``rules`` and within
    its per-frame budgets (times ``frame_scale``).

    The library rebuilds each bone's local rotation (rest rotation times the pose rotation,
    which blends as the pose rotation does) by nlerp where every bone is in quaternion mode (what
    Blender plays), else by slerp, and lerps its local translation; the keys are the fewest for
    which that rebuild is within the budget, proved. Euler bones play Euler blends instead, so
    the caller adds keys where a segment is over the budget.

    Raises
    ------
    ValueError
        keyposes is not installed in Blender's Python (the message says how to install it), or
        the bones scale (the library's rebuild has no scale).
    """
    skeleton = constraints.skeleton(names, parents, "the exact optimum")
    import keyposes
    from keyposes.rotations import make_continuous, matrix_to_quat
    try:  # keyposes 0.2 (selection.optimal package), then 0.1
        from keyposes.selection.optimal.position_cost import position_model_from_arrays
        from keyposes.selection.optimal.positions import fewest_keys
    except ImportError:
        try:
            from keyposes.selection.position_cost import position_model_from_arrays  # type: ignore[no-redef]
            from keyposes.selection.position_optimal import fewest_keys  # type: ignore[no-redef]
        except ImportError:
            raise ValueError(f"keyposes {keyposes.__version__} in Blender's Python has no exact cm optimum: "
                             f"{sys.executable} -m pip install -U keyposes") from None
    if np.abs(ch.scales - 1.0).max() > 1e-6:
        raise ValueError("the exact optimum does not model bone scale, and this action scales bones: "
                         "choose optimal, greedy or uniform")
    R = ch.rotation_matrices(ch.quaternions, ch.eulers)  # (n, nb, 3, 3)
    local = rest_local[None, :, :3, :3] @ R
    quats = make_continuous(matrix_to_quat(local))
    trans = (rest_local[None, :, :3, 3] + np.einsum("bij,fbj->fbi", rest_local[:, :3, :3], ch.locations)) * cm
    weights = np.zeros(len(names))
    weights[joints] = 1.0
    # quaternion bones play nlerp in Blender: the library's nlerp rebuild is then exactly what
    # Blender plays (nlerp commutes with the constant rest rotation); Euler bones blend their
    # angles, which no library rebuild models here, so slerp and the repair
    played = {"rebuild": "nlerp"} if all(m == "QUATERNION" for m in ch.modes) else {}
    try:  # keyposes with the cubic optimum (its tangent fit is the one the Bezier handles use)
        from keyposes.selection.optimal.cubic import fewest_cubic_keys
    except ImportError:
        fewest_cubic_keys = None

    def model(a, b, frame_budgets, budget):
        """The position model of the rows ``a .. b`` (frame budgets in cm, or None)."""
        cut = slice(a, b + 1)
        per_frame = {} if frame_budgets is None else {"frame_budgets": frame_budgets[cut], "max_error": budget}
        try:
            return position_model_from_arrays(skeleton, heads_cm[cut], quats[cut], weights, translations=trans[cut],
                                              **played, **per_frame)
        except TypeError:  # a keyposes without rebuild modes or frame budgets
            if per_frame:
                raise ValueError(f"keyposes {keyposes.__version__} in Blender's Python has no per-frame budgets "
                                 f"(the foot drift): {sys.executable} -m pip install -U keyposes") from None
            return position_model_from_arrays(skeleton, heads_cm[cut], quats[cut], weights, translations=trans[cut])

    def keys_for(budget, cubic=False, rules=None, frame_scale=1.0):
        """The exact keys within ``budget`` (cm) honouring ``rules`` (forced rows, spacing, and
        per-frame budgets times ``frame_scale``), section by section between forced rows; None
        for ``cubic`` where the library has no cubic optimum."""
        n = heads_cm.shape[0]
        rules = rules or constraints.Rules(reduce.forced_rows(None, n))
        frame_budgets = None if rules.frame_budgets is None else rules.frame_budgets * frame_scale
        if cubic and fewest_cubic_keys is None:
            return None
        spacing = {"min_spacing": rules.min_spacing} if rules.min_spacing > 1 else {}

        def fewest_in(a, b):
            m = model(a, b, frame_budgets, budget)
            if cubic:
                return fewest_cubic_keys(m, budget, **spacing).keys
            return fewest_keys(m, budget, **spacing).keys

        if rules.forced.size == 2:
            return fewest_in(0, n - 1)
        from keyposes.selection.forced import fewest_by_sections

        return fewest_by_sections(fewest_in, rules.forced)

    return keys_for


def choose_keys(method, heads_cm, joints, played_cm, *, n_keys=None, max_error_cm=None, exact=None,
                segment_cm=None, bezier=False, rules=None, budget_cm=None):
    """Keys (rows) by ``method``: a count, or the fewest whose played error is within a cm budget.

    ``played_cm(keys)`` is the error as Blender plays the keys (the model; with per-frame
    budgets, :func:`.played.excess`). For ``exact`` the library's optimum for its own rebuild is
    taken and, where Blender's way of playing a segment is over the budget, keys are added
    inside that segment only (:func:`.reduce.repair` with ``segment_cm(a, b)``, the played error
    of one segment). ``rules`` (:class:`.constraints.Rules`): forced rows and the least spacing
    every method holds, per-frame budgets (defined for the budget ``budget_cm``, scaled to a
    tighter ``max_error_cm``).
    """
    n = heads_cm.shape[0]
    rules = rules or constraints.Rules(reduce.forced_rows(None, n))
    m = rules.min_spacing
    if method == "exact":
        if max_error_cm is None:
            raise ValueError("the exact optimum answers an error budget, not a key count")
        scale = max_error_cm / (budget_cm or max_error_cm)
        # the library's keys for a few budgets of its own rebuild, each repaired where Blender's
        # way of playing is over: Bezier keys play closer than linear ones, so looser linear
        # budgets are tried for them; the fewest keys win
        asks = [(factor, False) for factor in (EXACT_FACTORS_BEZIER if bezier else EXACT_FACTORS_LINEAR)]
        if bezier:  # the library's cubic optimum: the same tangent fit, in its own channels
            asks.append((1.0, True))
        best, failed = None, None
        for factor, cubic in asks:
            try:
                keys = exact(factor * max_error_cm, cubic=cubic, rules=rules, frame_scale=factor * scale)
                if keys is None:
                    continue
                keys = reduce.repair(keys, max_error_cm, segment_cm, min_spacing=m)
            except ValueError as exc:  # no key set of this candidate keeps the spacing: the others may
                failed = failed or exc
                continue
            if best is None or len(keys) < len(best):
                best = keys
        if best is None:
            raise failed or ValueError("the library found no keys")
        return best
    select = _candidates(method, heads_cm, joints, rules)
    if max_error_cm is None:
        return select(n_keys)
    return reduce.fewest_keys(select, played_cm, max_error_cm, n_min=rules.forced.size,
                              n_max=reduce.most_keys(n, rules.forced, m))


def _values(ch: played.Channels, b: int, prop: str, index: int):
    return {"location": ch.locations, "scale": ch.scales, "rotation_quaternion": ch.quaternions,
            "rotation_euler": ch.eulers}[prop][:, b, index]


def write_key_action(obj, source, frames, rows, names, ch, name, interpolation):
    """A new action with every F-curve of ``source`` keyed at ``frames`` only (``rows`` of the
    sampled frames), the values the continuous channels, Bezier handles from fitted tangents."""
    action = bpy.data.actions.new(name)
    obj.animation_data.action = action
    index = {n: i for i, n in enumerate(names)}
    for fc in _fcurves(source):
        group = fc.group.name if fc.group else None
        bone, prop = _target(fc)
        if bone in index and prop in ("location", "scale", "rotation_quaternion", "rotation_euler"):
            series = _values(ch, index[bone], prop, fc.array_index)
        else:  # not a pose-bone channel: sampled as Blender evaluates it
            series = np.array([fc.evaluate(float(f)) for f in range(int(frames[0]), int(frames[-1]) + 1)])
        values = series[rows]
        new = _new_fcurve(action, obj, fc.data_path, fc.array_index, group)
        new.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2] = frames
        co[1::2] = values
        new.keyframe_points.foreach_set("co", co.tolist())
        if interpolation == "LINEAR":
            for k in new.keyframe_points:
                k.interpolation = "LINEAR"
        else:
            a, b = played.fit_tangents(rows, series[:, None])
            left, right = keyfile.bezier_handles(frames, values, a[:, 0], b[:, 0])
            for k, hl, hr in zip(new.keyframe_points, left, right, strict=True):
                k.interpolation = "BEZIER"
                k.handle_left_type = k.handle_right_type = "FREE"
                k.handle_left = tuple(hl)
                k.handle_right = tuple(hr)
        new.update()
    return action


def played_in_blender(context, obj, names, frames) -> np.ndarray:
    """The bones' heads (armature space) as Blender evaluates the assigned action at every frame."""
    pbones = [obj.pose.bones[n] for n in names]
    out = np.empty((len(frames), len(names), 3))
    for f, frame in enumerate(frames):
        context.scene.frame_set(int(frame))
        out[f] = [tuple(pb.head) for pb in pbones]
    return out


class KEYPOSES_OT_reduce(bpy.types.Operator):
    """Write a new action that holds only the key poses of the active armature's action"""

    bl_idname = "keyposes.reduce_to_key_poses"
    bl_label = "Reduce to key poses"
    bl_options = {"REGISTER", "UNDO"}

    budget: EnumProperty(  # type: ignore[valid-type]
        name="Budget",
        items=[("ERROR", "Error (cm)", "The fewest key poses whose largest joint error, as Blender plays them, "
                                       "stays within the budget"),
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
        name="Result",
        items=[("LINEAR", "Linear", "Linear keys"),
               ("BEZIER", "Bezier", "Bezier keys, handles from tangents fitted to the frames between keys")],
        default="LINEAR",
    )
    frame_start: IntProperty(name="First frame", default=0, description="0: the action's first frame")  # type: ignore[valid-type]
    frame_end: IntProperty(name="Last frame", default=0, description="0: the action's last frame")  # type: ignore[valid-type]
    # keys every method holds, and limits beside the budget (the library's key constraints)
    force_frames: StringProperty(  # type: ignore[valid-type]
        name="Forced frames", default="",
        description="Scene frames that must be keys, comma-separated (e.g. 1,120,240)",
    )
    contact_keys: BoolProperty(  # type: ignore[valid-type]
        name="Keys at contacts", default=False,
        description="A key at every foot contact onset and release (needs keyposes in Blender's Python)",
    )
    apex_keys: BoolProperty(  # type: ignore[valid-type]
        name="Keys at jump apexes", default=False,
        description="A key at every jump apex (needs keyposes in Blender's Python)",
    )
    hold_keys: BoolProperty(  # type: ignore[valid-type]
        name="Keys at holds", default=False,
        description="Both ends of every hold (every bone still), so that it stays still "
                    "(needs keyposes in Blender's Python)",
    )
    min_spacing: IntProperty(  # type: ignore[valid-type]
        name="Least spacing", default=1, min=1, description="No two keys closer than this many frames",
    )
    foot_drift_cm: FloatProperty(  # type: ignore[valid-type]
        name="Foot drift (cm)", default=0.0, min=0.0, soft_max=5.0,
        description="With an error budget: on every frame of a contact span, that foot bone within this of the "
                    "action, beside the budget for every bone; 0: off (needs keyposes in Blender's Python)",
    )
    use_floor_height: BoolProperty(  # type: ignore[valid-type]
        name="Set the floor", default=False, description="Off: the floor is estimated from the feet",
    )
    floor_height_cm: FloatProperty(name="Floor height (cm)", default=0.0, description="World z of the floor, cm")  # type: ignore[valid-type]
    contact_height_cm: FloatProperty(  # type: ignore[valid-type]
        name="Contact height (cm)", default=5.0, min=0.001,
        description="A foot bone lower than this above the floor (less its resting height) may be in contact",
    )
    contact_speed: FloatProperty(  # type: ignore[valid-type]
        name="Contact speed (m/s)", default=0.5, min=0.001,
        description="A foot bone locks under this horizontal speed and is released over twice it",
    )
    min_contact: IntProperty(name="Shortest contact", default=3, min=1, description="Frames")  # type: ignore[valid-type]
    hold_frames: IntProperty(name="Shortest hold", default=10, min=2, description="Frames")  # type: ignore[valid-type]

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "ARMATURE" and obj.animation_data and obj.animation_data.action

    def _rules(self, context, obj, heads, names, parents, lo) -> constraints.Rules:
        """The constraint options on the sampled heads (armature space, Blender units)."""
        world = heads @ np.array(obj.matrix_world)[:3, :3].T + np.array(obj.matrix_world)[:3, 3]
        render = context.scene.render
        return constraints.library_rules(
            world * 100.0 * context.scene.unit_settings.scale_length, names, parents, render.fps / render.fps_base,
            lo, forced_frames=constraints.parse_frames(self.force_frames), min_spacing=self.min_spacing,
            contact_keys=self.contact_keys, apex_keys=self.apex_keys, hold_keys=self.hold_keys,
            foot_drift_cm=self.foot_drift_cm or None,
            floor_cm=self.floor_height_cm if self.use_floor_height else None,
            contact_height_cm=self.contact_height_cm, contact_speed_m_s=self.contact_speed,
            min_contact=self.min_contact, hold_frames=self.hold_frames)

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
        budget = None if self.budget == "COUNT" else float(self.max_error_cm)
        if self.foot_drift_cm and budget is None:
            self.report({"ERROR"}, "the foot drift goes with an error budget (cm), not a key count")
            return {"CANCELLED"}
        try:
            names, parents, rest_local, ch, heads = sample_action(context, obj, source, frames)
            rules = self._rules(context, obj, heads, names, parents, lo)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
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
        allow = None if budget is None else rules.allowance(budget, joints)

        def model_heads_cm(keys):
            return played.played_heads(ch, rest_local, parents, keys, self.interpolation)[:, joints] * cm

        def model_cm(keys):
            return played.excess(heads_cm[:, joints], model_heads_cm(keys), budget or 1.0, allow)

        def segment_cm(a, b):
            return played.segment_error_cm(ch, rest_local, parents, heads_cm, cm, joints, a, b, self.interpolation,
                                           allowance=allow, max_error_cm=budget or 1.0)

        try:
            exact = (library_exact(names, parents, rest_local, ch, heads_cm, cm, joints)
                     if self.method == "exact" else None)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        target, tries, action = budget, 0, None
        while True:
            tries += 1
            try:
                if budget is None:
                    keys = choose_keys(self.method, heads_cm, joints, model_cm, n_keys=min(self.n_keys, len(frames)),
                                       rules=rules)
                else:
                    keys = choose_keys(self.method, heads_cm, joints, model_cm, max_error_cm=target, exact=exact,
                                       segment_cm=segment_cm, bezier=self.interpolation == "BEZIER", rules=rules,
                                       budget_cm=budget)
            except ValueError as exc:
                obj.animation_data.action = source
                if action is not None:  # an earlier search's action, over budget: not kept
                    bpy.data.actions.remove(action)
                    exc = ValueError(f"Blender plays the key poses over the {budget} cm budget, and a tighter "
                                     f"search failed: {exc}; nothing written")
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            model_err = played.max_error_cm(heads_cm[:, joints], model_heads_cm(keys))[0]
            key_frames = frames[keys]
            if action is not None:
                obj.animation_data.action = source
                bpy.data.actions.remove(action)
            action = write_key_action(obj, source, key_frames, keys, names, ch, f"{source.name}_keys",
                                      self.interpolation)
            in_blender = played_in_blender(context, obj, names, frames)[:, joints] * cm
            played_err, played_mean = played.max_error_cm(heads_cm[:, joints], in_blender)
            played_excess = played.excess(heads_cm[:, joints], in_blender, budget or 1.0, allow)
            if budget is None or played_excess <= budget:
                break
            tighter = target - (played_excess - budget) - 1e-4  # Blender differs from the model: ask tighter
            if tries > MAX_RETRIES or tighter <= 0:
                bpy.data.actions.remove(action)
                obj.animation_data.action = source
                over = "the foot drift or " if allow is not None and played_err <= budget else ""
                self.report({"ERROR"}, f"Blender plays the key poses {played_err:.3f} cm from the action, over "
                                       f"{over}the {budget} cm budget, after {tries} searches: nothing written")
                return {"CANCELLED"}
            target = tighter
        action["keyposes"] = self._record(source, budget, key_frames, keys, frames, model_err, played_err,
                                          played_mean, tries, left_out, rules, heads_cm[:, joints], in_blender, joints)
        feet = action["keyposes"].get("played_foot_drift_cm")
        feet = "" if feet is None else f", planted feet within {feet:.3f} cm"
        if rules.contacts is not None and "note" in rules.contacts:  # no foot bone: nothing planted
            self.report({"WARNING"}, rules.contacts["note"])
        self.report({"INFO"}, f"{len(keys)} key poses of {len(frames)} frames: {played_err:.3f} cm max{feet} as "
                              f"Blender plays '{action.name}'")
        return {"FINISHED"}

    def _record(self, source, budget, key_frames, keys, frames, model_err, played_err, played_mean, tries,
                left_out, rules, original_cm, played_cm, joints) -> dict:
        """``action["keyposes"]``: what was asked, the keys, the errors as Blender plays them, and
        the contacts found (scene frames)."""
        info = {
            "source_action": source.name,
            "method": self.method,
            "budget": self.budget,
            "max_error_cm": budget if budget is not None else -1.0,
            "frames": [int(f) for f in key_frames],
            "n_keys": int(len(keys)),
            "n_frames": int(len(frames)),
            "error_cm": model_err,
            "played_error_cm": played_err,
            "played_mean_error_cm": played_mean,
            "searches": tries,
            "interpolation": self.interpolation,
            "left_out": sorted(left_out),
            "forced_frames": [int(f) + int(frames[0]) for f in rules.forced],
            "min_spacing": rules.min_spacing,
        }
        if self.foot_drift_cm:
            info["foot_drift_cm"] = float(self.foot_drift_cm)
        if rules.frame_budgets is not None:  # the largest distance of a bone under a frame budget
            under = np.isfinite(rules.frame_budgets[:, joints])
            d = np.linalg.norm(played_cm - original_cm, axis=-1)
            info["played_foot_drift_cm"] = float(d[under].max()) if under.any() else 0.0
        if rules.contacts is not None:
            info["contacts"] = rules.contacts
        return info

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
        if info and "played_error_cm" in info:
            layout.label(text=f"{info['n_keys']} keys of {info['n_frames']} frames")
            layout.label(text=f"max error {info['played_error_cm']:.3f} cm as Blender plays it")
            if "played_foot_drift_cm" in info:
                layout.label(text=f"planted feet within {info['played_foot_drift_cm']:.3f} cm")
            if "contacts" in info:
                spans = sum(len(v) for v in info["contacts"]["contacts"].values())
                layout.label(text=f"{spans} contact spans (action['keyposes']['contacts'])")


_CLASSES = (KEYPOSES_OT_reduce, KEYPOSES_OT_import, KEYPOSES_PT_panel)


def register():
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
