"""FBX (binary 7.4) writing: the skeleton and one take holding only the key poses.

What is written (see ``docs/export.md``):

* One ``Model`` of type ``LimbNode`` (with its ``NodeAttribute``) per joint, parented as in
  the file, plus one unanimated leaf ``<joint>_end`` per ``End Site``; each holds its rest
  ``OFFSET`` as ``Lcl Translation``, a zero ``Lcl Rotation``, and the joint's rotation order
  (``RotationOrder``, with ``RotationActive`` set, without which Blender's importer reads
  every node as XYZ). No mesh, skin or bind pose: importers build the armature from the
  limb nodes (Blender does).
* One ``AnimationStack`` (named after the clip) with one ``AnimationLayer``; per joint with
  rotation channels an ``AnimationCurveNode`` on ``Lcl Rotation`` with one linear
  ``AnimationCurve`` per rotation channel of the file, per joint with position channels one
  on ``Lcl Translation`` with three curves. Every curve holds exactly one key per key pose,
  at the key's time and nothing in between (whole-pose keys).
* FBX has no quaternion curves: a rotation is three Euler curves, each interpolated on its
  own. The curves are the file's own channels in the file's own order (BVH ``Zrotation
  Xrotation Yrotation``, ``R = Rz Rx Ry``, is FBX order ``YXZ``: FBX names the axis applied
  first), made continuous over the frames of the span by keyposes' unwrapping and Euler filter
  (:func:`keyposes.features.unwrapped_channels`), so that a joint turning from 179 to 181
  degrees is not played the long way round. What an FBX player shows between keys is
  therefore exactly keyposes' ``linear`` rebuild (channels interpolated), not the ``slerp``
  one; :func:`euler_played_positions` computes it and ``export`` reports both.
* Lengths in centimetres (``UnitScaleFactor = 1``, FBX's own unit), axes as in the clip
  (Y up, Z front, X right: right-handed, as BVH conventionally is), the frame rate in
  ``GlobalSettings`` (``TimeMode``: the standard FBX mode when the rate is one, else
  ``eCustom`` with ``CustomFrameRate``), key times in FBX ticks (46,186,158,000 per second)
  from the first key.
* The keyposes metadata (source, rate, the keys as file frames) as a JSON string in the
  stack's user property ``keyposes``.
"""

from __future__ import annotations

import json

import numpy as np

from keyposes.exporters._fbx_binary import CREATION_TIME, FILE_ID, VERSION, Node, encode
from keyposes.exporters._pose import KeyPoses
from keyposes.features import unwrapped_channels
from keyposes.kinematics import forward_kinematics, local_quaternions, local_translations
from keyposes.motion import ROTATION_CHANNELS, Motion
from keyposes.reconstruction import interpolate
from keyposes.rotations import _complete_order

__all__ = [
    "KTIME_PER_SECOND",
    "FBX_ROTATION_ORDERS",
    "curve_count",
    "euler_played_positions",
    "fbx_bytes",
    "fbx_euler_keys",
]

#: FBX time ticks per second (FBX 7.x).
KTIME_PER_SECOND = 46_186_158_000
#: FBX ``RotationOrder`` enum, by FBX's name (the axis applied first comes first).
FBX_ROTATION_ORDERS = {"XYZ": 0, "XZY": 1, "YZX": 2, "YXZ": 3, "ZXY": 4, "ZYX": 5}
# FBX ``TimeMode`` values of the standard rates (FbxTime::EMode); anything else is eCustom.
_TIME_MODES = (
    (120.0, 1),
    (100.0, 2),
    (60.0, 3),
    (50.0, 4),
    (48.0, 5),
    (30.0, 6),
    (25.0, 10),
    (24.0, 11),
    (96.0, 15),
    (72.0, 16),
)
_CUSTOM_TIME_MODE = 14
_LINEAR_KEY = 1 << 2  # KeyAttrFlags: eInterpolationLinear
_KEY_VERSION = 4008
_KEY_ATTR_DATA = np.array([0, 0, 0x0F3F0F3F, 0], dtype="<i4").view("<f4")
_AXES = "XYZ"


def fbx_order(bvh_order: str) -> str:
    """FBX's name of a keyposes (BVH, intrinsic) rotation order, completed to three axes.

    ``"ZXY"`` (``R = Rz Rx Ry``) is ``"YXZ"`` in FBX; a short order gets the missing axes
    last in keyposes' terms (with angle 0), e.g. ``"ZX"`` -> ``"ZXY"`` -> ``"YXZ"``.
    """
    return _complete_order(bvh_order)[::-1]


def time_mode(fps: float) -> int:
    """The FBX ``TimeMode`` of a rate: a standard mode when it is one (to 1e-9), else eCustom."""
    for rate, mode in _TIME_MODES:
        if abs(fps - rate) <= 1e-9 * rate:
            return mode
    return _CUSTOM_TIME_MODE


def fbx_euler_keys(motion: Motion, kp: KeyPoses) -> tuple[list[list[tuple[int, np.ndarray]]], np.ndarray]:
    """The rotation curves' key values: each joint's rotation channels, continuous, at the keys.

    Returns
    -------
    rotation_curves : list, one entry per joint
        ``[(axis, values)]`` for each rotation channel of the joint (axis 0, 1, 2 for X, Y,
        Z; values of shape (n_keys,), degrees), empty for a joint without rotation channels.
    channels : ndarray of shape (n_span, n_channels)
        The span's channels with rotation columns unwrapped and Euler-filtered (degrees; file
        units for positions): the curves are its key rows.
    """
    skel = motion.skeleton
    assert skel is not None
    span = motion.frames(int(kp.keys[0]), int(kp.keys[-1]) + 1)
    U = unwrapped_channels(span)
    starts = skel.channel_offsets()
    rows = kp.key_rows
    curves: list[list[tuple[int, np.ndarray]]] = []
    for j in range(skel.n_joints):
        curves.append(
            [
                (_AXES.index(c[0]), U[rows, starts[j] + i])
                for i, c in enumerate(skel.channels[j])
                if c in ROTATION_CHANNELS
            ]
        )
    return curves, U


def curve_count(motion: Motion, kp: KeyPoses) -> int:
    """How many ``AnimationCurve`` records the file holds: one per rotation channel of the file,
    three per translating joint (each with its own ``KeyTime`` and ``KeyValueFloat`` arrays)."""
    skel = motion.skeleton
    assert skel is not None
    return sum(len(skel.rotation_order(j)) for j in range(skel.n_joints)) + 3 * int(np.count_nonzero(kp.translates))


def euler_played_positions(motion: Motion, kp: KeyPoses) -> np.ndarray:
    """What an FBX player shows at every frame of the span: each curve interpolated linearly.

    That is keyposes' ``linear`` rebuild of the span (unwrapped, Euler-filtered channels
    interpolated between the keys), through forward kinematics.

    Returns
    -------
    ndarray of shape (n_span, n_joints, 3)
        World joint positions, centimetres.
    """
    _, U = fbx_euler_keys(motion, kp)
    span = motion.frames(int(kp.keys[0]), int(kp.keys[-1]) + 1)
    played = interpolate(U, kp.key_rows)
    q = local_quaternions(span, played)
    t = local_translations(span, played) * motion.cm_per_unit
    return forward_kinematics(q, t, kp.parents)


def _p(name: str, type_: str, label: str, flags: str, *values: tuple[str, object]) -> tuple[str, list]:
    return "P", [("S", name), ("S", type_), ("S", label), ("S", flags), *values]


def _props70(parent: Node, *records: tuple[str, list]) -> Node:
    node = parent.add("Properties70")
    for name, props in records:
        node.add(name, *props)
    return node


def _vec(code: str, v) -> list[tuple[str, object]]:
    return [(code, float(x)) for x in v]


class _Ids:
    """Unique, stable object ids (int64, never 0: 0 is the scene's root)."""

    def __init__(self) -> None:
        self.n = 1_000_000

    def __call__(self) -> int:
        self.n += 1
        return self.n


def fbx_bytes(motion: Motion, kp: KeyPoses, *, meta: dict) -> bytes:
    """The bytes of a binary FBX 7.4 file holding the skeleton and the key poses of ``kp``.

    Parameters
    ----------
    motion : Motion
        The skeletal clip ``kp`` was made from (its channels give the Euler curves).
    kp : KeyPoses
        From :func:`keyposes.exporters._pose.key_poses`.
    meta : dict
        JSON-ready keyposes metadata, stored on the animation stack.
    """
    skel = motion.skeleton
    assert skel is not None
    cm = 100.0  # kp lengths are metres; FBX's unit here is the centimetre
    ticks = np.rint(kp.times * KTIME_PER_SECOND).astype(np.int64)
    t_end = int(ticks[-1])
    fps = float(motion.fps)
    rot_curves, _ = fbx_euler_keys(motion, kp)
    n = len(kp.names)
    ids = _Ids()
    objects = Node("Objects")
    connections = Node("Connections")
    counts = {"Model": 0, "NodeAttribute": 0, "AnimationCurveNode": 0, "AnimationCurve": 0}

    def oo(child: int, parent: int) -> None:
        connections.add("C", ("S", "OO"), ("L", child), ("L", parent))

    def op(child: int, parent: int, prop: str) -> None:
        connections.add("C", ("S", "OP"), ("L", child), ("L", parent), ("S", prop))

    def limb(name: str, translation, order: str, parent_id: int) -> int:
        attr_id, model_id = ids(), ids()
        attr = objects.add("NodeAttribute", ("L", attr_id), ("S", f"{name}\x00\x01NodeAttribute"), ("S", "LimbNode"))
        _props70(attr, _p("Size", "double", "Number", "", ("D", 1.0)))
        attr.add("TypeFlags", ("S", "Skeleton"))
        model = objects.add("Model", ("L", model_id), ("S", f"{name}\x00\x01Model"), ("S", "LimbNode"))
        model.add("Version", ("I", 232))
        _props70(
            model,
            _p("RotationOrder", "enum", "", "", ("I", FBX_ROTATION_ORDERS[order])),
            _p("RotationActive", "bool", "", "", ("I", 1)),
            _p("Lcl Translation", "Lcl Translation", "", "A", *_vec("D", translation)),
            _p("Lcl Rotation", "Lcl Rotation", "", "A", ("D", 0.0), ("D", 0.0), ("D", 0.0)),
            _p("Lcl Scaling", "Lcl Scaling", "", "A", ("D", 1.0), ("D", 1.0), ("D", 1.0)),
        )
        model.add("Shading", ("C", True))
        model.add("Culling", ("S", "CullingOff"))
        oo(attr_id, model_id)
        oo(model_id, parent_id)
        counts["Model"] += 1
        counts["NodeAttribute"] += 1
        return model_id

    model_ids: list[int] = []
    orders: list[str] = []
    for j in range(n):
        p = kp.parents[j]
        order = fbx_order(skel.rotation_order(j)) if skel.rotation_order(j) else "XYZ"
        orders.append(order)
        model_ids.append(limb(kp.names[j], kp.rest_translations[j] * cm, order, model_ids[p] if p >= 0 else 0))
    taken = set(kp.names)
    for j, off in kp.end_sites:
        name, i = f"{kp.names[j]}_end", 2
        while name in taken:
            name, i = f"{kp.names[j]}_end_{i}", i + 1
        taken.add(name)
        limb(name, off * cm, "XYZ", model_ids[j])

    stack_name = meta.get("name") or "keys"
    stack_id, layer_id = ids(), ids()
    stack = objects.add("AnimationStack", ("L", stack_id), ("S", f"{stack_name}\x00\x01AnimStack"), ("S", ""))
    _props70(
        stack,
        _p("LocalStart", "KTime", "Time", "", ("L", 0)),
        _p("LocalStop", "KTime", "Time", "", ("L", t_end)),
        _p("ReferenceStart", "KTime", "Time", "", ("L", 0)),
        _p("ReferenceStop", "KTime", "Time", "", ("L", t_end)),
        _p("keyposes", "KString", "", "U", ("S", json.dumps(meta, sort_keys=True))),
    )
    objects.add("AnimationLayer", ("L", layer_id), ("S", "BaseLayer\x00\x01AnimLayer"), ("S", ""))
    oo(layer_id, stack_id)

    def curve_node(model_id: int, prop: str, short: str, defaults, curves) -> None:
        node_id = ids()
        node = objects.add("AnimationCurveNode", ("L", node_id), ("S", f"{short}\x00\x01AnimCurveNode"), ("S", ""))
        _props70(
            node, *[_p(f"d|{a}", "Number", "", "A", ("D", float(d))) for a, d in zip(_AXES, defaults, strict=True)]
        )
        oo(node_id, layer_id)
        op(node_id, model_id, prop)
        counts["AnimationCurveNode"] += 1
        for axis, values in curves:
            curve_id = ids()
            curve = objects.add("AnimationCurve", ("L", curve_id), ("S", "\x00\x01AnimCurve"), ("S", ""))
            curve.add("Default", ("D", float(defaults[axis])))
            curve.add("KeyVer", ("I", _KEY_VERSION))
            curve.add("KeyTime", ("l", ticks))
            curve.add("KeyValueFloat", ("f", values))
            # one attribute shared by every key (KeyAttrRefCount): linear interpolation; the
            # four data floats (tangent slopes, weights) are unused by linear keys and hold
            # the FBX SDK's defaults (the third is the bit pattern 0x0F3F0F3F, as SDK files have)
            curve.add("KeyAttrFlags", ("i", [_LINEAR_KEY]))
            curve.add("KeyAttrDataFloat", ("f", _KEY_ATTR_DATA))
            curve.add("KeyAttrRefCount", ("i", [len(values)]))
            op(curve_id, node_id, f"d|{_AXES[axis]}")
            counts["AnimationCurve"] += 1

    for j in range(n):
        if rot_curves[j]:
            curve_node(model_ids[j], "Lcl Rotation", "R", (0.0, 0.0, 0.0), rot_curves[j])
        if kp.translates[j]:
            tr = kp.translations[:, j] * cm
            curve_node(
                model_ids[j], "Lcl Translation", "T", kp.rest_translations[j] * cm, [(a, tr[:, a]) for a in range(3)]
            )

    header = Node("FBXHeaderExtension")
    header.add("FBXHeaderVersion", ("I", 1003))
    header.add("FBXVersion", ("I", VERSION))
    header.add("EncryptionType", ("I", 0))
    stamp = header.add("CreationTimeStamp")
    for field, value in (
        ("Version", 1000),
        ("Year", 1970),
        ("Month", 1),
        ("Day", 1),
        ("Hour", 10),
        ("Minute", 0),
        ("Second", 0),
        ("Millisecond", 0),
    ):
        stamp.add(field, ("I", value))
    creator = f"keyposes {meta.get('keyposes_version', '')}".strip()
    header.add("Creator", ("S", creator))

    settings = Node("GlobalSettings")
    settings.add("Version", ("I", 1000))
    _props70(
        settings,
        _p("UpAxis", "int", "Integer", "", ("I", 1)),
        _p("UpAxisSign", "int", "Integer", "", ("I", 1)),
        _p("FrontAxis", "int", "Integer", "", ("I", 2)),
        _p("FrontAxisSign", "int", "Integer", "", ("I", 1)),
        _p("CoordAxis", "int", "Integer", "", ("I", 0)),
        _p("CoordAxisSign", "int", "Integer", "", ("I", 1)),
        _p("OriginalUpAxis", "int", "Integer", "", ("I", 1)),
        _p("OriginalUpAxisSign", "int", "Integer", "", ("I", 1)),
        _p("UnitScaleFactor", "double", "Number", "", ("D", 1.0)),
        _p("OriginalUnitScaleFactor", "double", "Number", "", ("D", 1.0)),
        _p("TimeMode", "enum", "", "", ("I", time_mode(fps))),
        _p("TimeSpanStart", "KTime", "Time", "", ("L", 0)),
        _p("TimeSpanStop", "KTime", "Time", "", ("L", t_end)),
        _p("CustomFrameRate", "double", "Number", "", ("D", fps)),
    )

    documents = Node("Documents")
    documents.add("Count", ("I", 1))
    doc = documents.add("Document", ("L", ids()), ("S", "Scene"), ("S", "Scene"))
    _props70(doc, _p("SourceObject", "object", "", ""), _p("ActiveAnimStackName", "KString", "", "", ("S", stack_name)))
    doc.add("RootNode", ("L", 0))

    definitions = Node("Definitions")
    definitions.add("Version", ("I", 100))
    per_type = {"GlobalSettings": 1, **counts, "AnimationStack": 1, "AnimationLayer": 1}
    definitions.add("Count", ("I", sum(per_type.values())))
    for type_name, count in per_type.items():
        definitions.add("ObjectType", ("S", type_name)).add("Count", ("I", count))

    takes = Node("Takes")
    takes.add("Current", ("S", stack_name))
    take = takes.add("Take", ("S", stack_name))
    take.add("FileName", ("S", f"{stack_name}.tak"))
    take.add("LocalTime", ("L", 0), ("L", t_end))
    take.add("ReferenceTime", ("L", 0), ("L", t_end))

    top = [
        header,
        Node("FileId", [("R", FILE_ID)]),
        Node("CreationTime", [("S", CREATION_TIME)]),
        Node("Creator", [("S", creator)]),
        settings,
        documents,
        Node("References"),
        definitions,
        objects,
        connections,
        takes,
    ]
    return encode(top)
