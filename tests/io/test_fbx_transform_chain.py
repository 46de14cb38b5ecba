"""FBX's transform chain, checked against the FBX SDK's documented formula, not against ufbx.

A hand-written ASCII FBX 7.5 file with three bones whose transforms use every part of the
chain (translation, rotation offset and pivot, pre-rotation, rotation in a non-default order,
post-rotation, scaling offset and pivot), one linear and one constant (stepped) curve. The
expected world positions come from the FBX SDK's formula (its ``FbxNode`` documentation)::

    World = ParentWorld * T * Roff * Rp * Rpre * R * Rpost^-1 * Rp^-1 * Soff * Sp * S * Sp^-1

with ``R`` the Euler rotation in the node's ``RotationOrder`` (``eEulerXYZ``: X first, about
the parent's axes) and pre/post rotations in XYZ; then the file's axes and unit.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keyposes.io import fbx, read
from keyposes.kinematics import joint_positions

pytestmark = pytest.mark.skipif(not fbx.engine_available(), reason="the extra fbx (pufbx) is not installed")

SEC = fbx.FBX_TICKS_PER_SECOND
V = "Vector3D"
ORDERS = {0: "xyz", 1: "xzy", 2: "yzx", 3: "yxz", 4: "zxy", 5: "zyx"}
HIPS = {
    "Lcl Translation": ("Lcl Translation", (1, 90, 2)),
    "PreRotation": (V, (0, 0, 30)),
    "RotationPivot": (V, (0, 5, 0)),
    "RotationOffset": (V, (1, 0, 0)),
    "Lcl Rotation": ("Lcl Rotation", (0, 10, 20)),
    "RotationActive": ("bool", (1,)),
}
SPINE = {
    "Lcl Translation": ("Lcl Translation", (0, 10, 0)),
    "PostRotation": (V, (0, 45, 10)),
    "RotationActive": ("bool", (1,)),
    "ScalingPivot": (V, (0, 2, 0)),
    "ScalingOffset": (V, (0.5, 0, 0)),
    "Lcl Scaling": ("Lcl Scaling", (1, 1, 1)),
    "Lcl Rotation": ("Lcl Rotation", (5, 0, 0)),
}
HAND = {"Lcl Translation": ("Lcl Translation", (3, 0, 0))}
LINEAR, CONSTANT = 4, 2  # FbxAnimCurveDef::EInterpolationType flags


def _model(mid: int, name: str, props: dict) -> str:
    lines = "\n".join(f'\t\t\tP: "{k}", "{t}", "", "A",{",".join(str(x) for x in v)}' for k, (t, v) in props.items())
    return (
        f'\tModel: {mid}, "Model::{name}", "LimbNode" {{\n\t\tProperties70:  {{\n{lines}\n\t\t}}\n\t}}\n'
        f'\tNodeAttribute: {mid + 1000}, "NodeAttribute::", "LimbNode" {{\n\t\tTypeFlags: "Skeleton"\n\t}}\n'
    )


def _curve(cid: int, times_s, values, flag: int) -> str:
    t = ",".join(str(round(x * SEC)) for x in times_s)
    v = ",".join(str(x) for x in values)
    return (
        f'\tAnimationCurve: {cid}, "AnimCurve::", "" {{\n\t\tDefault: 0\n\t\tKeyVer: 4009\n'
        f"\t\tKeyTime: *{len(times_s)} {{\n\t\t\ta: {t}\n\t\t}}\n"
        f"\t\tKeyValueFloat: *{len(values)} {{\n\t\t\ta: {v}\n\t\t}}\n"
        f"\t\tKeyAttrFlags: *1 {{\n\t\t\ta: {flag}\n\t\t}}\n"
        f"\t\tKeyAttrDataFloat: *4 {{\n\t\t\ta: 0,0,0,0\n\t\t}}\n"
        f"\t\tKeyAttrRefCount: *1 {{\n\t\t\ta: {len(times_s)}\n\t\t}}\n\t}}\n"
    )


def _curve_node(nid: int, name: str, xyz) -> str:
    props = "\n".join(f'\t\t\tP: "d|{a}", "Number", "", "A",{v}' for a, v in zip("XYZ", xyz, strict=True))
    return (
        f'\tAnimationCurveNode: {nid}, "AnimCurveNode::{name}", "" {{\n\t\tProperties70:  {{\n{props}\n\t\t}}\n\t}}\n'
    )


def write_scene(
    path, *, order: int, axes=(1, 1, 2, 1, 0, 1), unit: float = 1.0, seconds: int = 1, y_turn: float = 0.0
) -> None:
    """The three-bone scene at 30 fps: Hips' X rotation 0 -> 90 degrees linearly over ``seconds``
    (and its Y rotation 10 -> 10 + ``y_turn``), Spine's Y translation 10, then 20 from 0.5 s (a
    constant key)."""
    hips = dict(HIPS, RotationOrder=("enum", (order,)))
    up, up_sign, front, front_sign, coord, coord_sign = axes
    settings = "\n".join(
        f'\t\tP: "{k}", "int", "Integer", "",{v}'
        for k, v in (
            ("UpAxis", up),
            ("UpAxisSign", up_sign),
            ("FrontAxis", front),
            ("FrontAxisSign", front_sign),
            ("CoordAxis", coord),
            ("CoordAxisSign", coord_sign),
        )
    )
    text = (
        "; FBX 7.5.0 project file\nFBXHeaderExtension:  {\n\tFBXVersion: 7500\n}\n"
        f"GlobalSettings:  {{\n\tProperties70:  {{\n{settings}\n"
        f'\t\tP: "UnitScaleFactor", "double", "Number", "",{unit}\n'
        '\t\tP: "TimeMode", "enum", "", "",6\n\t}\n}\n'
        "Objects:  {\n"
        + _model(100, "Hips", hips)
        + _model(101, "Spine", SPINE)
        + _model(102, "Hand", HAND)
        + f'\tAnimationStack: 300, "AnimStack::Take 001", "" {{\n\t\tProperties70:  {{\n'
        f'\t\t\tP: "LocalStart", "KTime", "Time", "",0\n\t\t\tP: "LocalStop", "KTime", "Time", "",{seconds * SEC}\n'
        "\t\t}\n\t}\n"
        '\tAnimationLayer: 301, "AnimLayer::BaseLayer", "" {\n\t}\n'
        + _curve_node(302, "R", (0, 10, 20))
        + _curve(303, [0, seconds], [0, 90], LINEAR)
        + _curve(306, [0, seconds], [10, 10 + y_turn], LINEAR)
        + _curve_node(304, "T", (0, 10, 0))
        + _curve(305, [0, 0.5], [10, 20], CONSTANT)
        + "}\nConnections:  {\n"
        + "".join(
            f'\tC: "OO",{a},{b}\n'
            for a, b in (
                (100, 0),
                (101, 100),
                (102, 101),
                (1100, 100),
                (1101, 101),
                (1102, 102),
                (301, 300),
                (302, 301),
                (304, 301),
            )
        )
        + '\tC: "OP",302,100, "Lcl Rotation"\n\tC: "OP",303,302, "d|X"\n\tC: "OP",306,302, "d|Y"\n'
        + '\tC: "OP",304,101, "Lcl Translation"\n\tC: "OP",305,304, "d|Y"\n}\n'
    )
    path.write_text(text)


def _t(v) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = v
    return m


def _r(xyz, order: str = "xyz") -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler(order, [xyz["xyz".index(c)] for c in order], degrees=True).as_matrix()
    return m


def _local(props: dict, **animated) -> np.ndarray:
    def g(key, default=(0, 0, 0)):
        return np.array(animated.get(key, props.get(key, (None, default))[1]), dtype=float)

    order = ORDERS[int(props.get("RotationOrder", (None, (0,)))[1][0])]
    rp, sp = g("RotationPivot"), g("ScalingPivot")
    return (
        _t(g("Lcl Translation"))
        @ _t(g("RotationOffset"))
        @ _t(rp)
        @ _r(g("PreRotation"))
        @ _r(g("Lcl Rotation"), order)
        @ np.linalg.inv(_r(g("PostRotation")))
        @ _t(-rp)
        @ _t(g("ScalingOffset"))
        @ _t(sp)
        @ np.diag([*g("Lcl Scaling", (1, 1, 1)), 1.0])
        @ _t(-sp)
    )


def expected_positions(order: int, seconds: int = 1, y_turn: float = 0.0) -> np.ndarray:
    """World positions (file axes and units) of Hips, Spine, Hand on the frames, (n, 3, 3)."""
    hips = dict(HIPS, RotationOrder=("enum", (order,)))
    n = 30 * seconds + 1
    out = np.empty((n, 3, 3))
    for k in range(n):
        w = k / (n - 1)
        wh = _local(hips, **{"Lcl Rotation": (90.0 * w, 10 + y_turn * w, 20)})
        ws = wh @ _local(SPINE, **{"Lcl Translation": (0, 10 if k < 15 else 20, 0)})
        wa = ws @ _local(HAND)
        out[k] = [wh[:3, 3], ws[:3, 3], wa[:3, 3]]
    return out


@pytest.mark.parametrize("order", sorted(ORDERS))
def test_every_part_of_the_chain_and_each_rotation_order(tmp_path, order):
    path = tmp_path / "chain.fbx"
    write_scene(path, order=order)
    m = read(path)
    assert m.skeleton.names == ("Hips", "Spine", "Hand") and m.n_frames == 31
    # the bone's own rotation order is its channel order (FBX XYZ = BVH Zrotation Yrotation Xrotation)
    assert m.skeleton.rotation_order(0) == ORDERS[order][::-1].upper()
    np.testing.assert_allclose(joint_positions(m), expected_positions(order), atol=1e-6)
    # the stepped key is held, then jumps: Spine gets position channels
    assert "Yposition" in m.skeleton.channels[1]


def test_long_intervals_between_keys_follow_each_euler_channel(tmp_path):
    """Two Euler channels turning together over 120 frames between two keys: FBX interpolates
    each channel. ufbx's default bake samples an interval at most 32 times and blends
    quaternions between the samples (0.005 cm off here; 0.05 to 0.36 cm on sparse exports of
    real clips); the reader lifts that limit."""
    path = tmp_path / "long.fbx"
    write_scene(path, order=0, seconds=4, y_turn=120.0)
    m = read(path)
    assert m.n_frames == 121
    np.testing.assert_allclose(joint_positions(m), expected_positions(0, seconds=4, y_turn=120.0), atol=1e-6)


def test_axes_and_unit_are_converted(tmp_path):
    """3ds Max's axes (Z up, front -Y) and inches: positions come out Y up, Z front, in the file's
    unit with cm_per_unit = UnitScaleFactor."""
    path = tmp_path / "zup.fbx"
    write_scene(path, order=0, axes=(2, 1, 1, -1, 0, 1), unit=2.54)
    m = read(path)
    file_axes = expected_positions(0)
    want = np.stack([file_axes[..., 0], file_axes[..., 2], -file_axes[..., 1]], axis=-1)
    np.testing.assert_allclose(joint_positions(m), want, atol=1e-6)
    assert (m.cm_per_unit, m.length_unit, m.meta["axes"]) == (2.54, "in", "up +Z, front -Y")


def test_axes_that_are_not_three_different_axes_are_refused(tmp_path):
    path = tmp_path / "bad.fbx"
    write_scene(path, order=0, axes=(1, 1, 1, 1, 0, 1))
    with pytest.raises(fbx.FormatError, match="not three different axes"):
        read(path)


def test_a_take_too_long_to_hold_is_refused_before_anything_is_sized(tmp_path):
    path = tmp_path / "long.fbx"
    write_scene(path, order=0)
    stop = '"LocalStop", "KTime", "Time", "",'
    path.write_text(path.read_text().replace(f"{stop}{SEC}", f"{stop}{SEC * 10**8}"))
    with pytest.raises(
        fbx.FormatError,
        match=r"long.fbx: take 'Take 001' spans 1e\+08 s, 3e\+09 frames at 30 fps; "
        r"keyposes reads at most 1,000,000 frames",
    ):
        read(path)
