"""FBX export, read back by ufbx (through pufbx) and by a record walker of this file's own.

ufbx is the reference FBX engine here (``../shared/FBX.md``: it read every FBX file right and
agrees with Blender's importer within 0.0002 cm); these tests check what it finds in the file:
one key per key pose on every curve at the key's time, linear keys, the key values (as the
joint's local rotation and translation at each key), the rotation orders, and the pose it
plays at every frame of the span, which must be keyposes' ``linear`` (Euler channel) rebuild
and, at the keys, the original pose. pufbx exposes no GlobalSettings, so the rate, unit and
axes are read by the walker below (and by Blender, ``test_export_fbx_blender.py``).
"""

from __future__ import annotations

import json
import struct
import sys

import numpy as np
import pytest
from conftest import REPO, SHARED_DATA

import keyposes
from keyposes.errors import SettingsError
from keyposes.exporters import export
from keyposes.exporters._fbx import KTIME_PER_SECOND, euler_played_positions, fbx_order
from keyposes.exporters._pose import key_poses
from keyposes.motion import Motion, Skeleton
from keyposes.reconstruction import reconstruct

sys.path.insert(0, str(REPO / "tools"))
import ufbx_eval  # noqa: E402

CLIPS = [
    None,  # the bundled CMU 02_01 walk (ZYX, root translation only)
    SHARED_DATA / "other" / "bandai_namco" / "dataset-1_walk_normal_001.bvh",  # 30 fps, 6 channels per joint
    SHARED_DATA / "other" / "pymo" / "AV_8Walk_Meredith_HVHA_Rep1.bvh",  # XYZ order
    SHARED_DATA / "other" / "cmu_3dsmax_friendly" / "131_01.bvh",  # ZXY arms
]


def _clip(path, sample_bvh):
    path = sample_bvh if path is None else path
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return keyposes.read(path)


def _keys(motion, step):
    """Keys about ``step`` frames apart, plus a run one and two frames apart in the middle
    (intervals shorter than ufbx's "already baked" threshold of 1/19.5 s)."""
    first = 1 if motion.reference_frame == 0 else 0
    rng = np.random.default_rng(3)
    inner = np.arange(first + step, motion.n_frames - 1, step) + rng.integers(-step // 3, step // 3 + 1, 1)
    mid = motion.n_frames // 2
    dense = np.r_[mid : mid + 3, mid + 5 : mid + 12 : 2]
    inner = np.r_[inner, dense]
    return np.unique(np.r_[first, inner[(inner > first) & (inner < motion.n_frames - 1)], motion.n_frames - 1])


def _original_cm(motion, keys):
    kp = key_poses(motion, keys)
    return kp.positions_cm(kp.frame_rotations, kp.frame_translations)


# ---------------------------------------------------------------- the records, walked here


def _walk(data: bytes) -> list:
    """The records of a binary FBX 7.x file as nested ``(name, props, children)``; checks every end offset."""
    assert data[:23] == b"Kaydara FBX Binary  \x00\x1a\x00"
    version = struct.unpack_from("<I", data, 23)[0]
    wide = version >= 7500
    head = "<QQQ" if wide else "<III"

    def record(pos):
        end, n_props, props_len = struct.unpack_from(head, data, pos)
        pos += struct.calcsize(head)
        if end == 0:  # the null record closing a list: the header and an empty name
            assert data[pos] == 0
            return None, pos + 1
        name = data[pos + 1 : pos + 1 + data[pos]].decode()
        pos += 1 + data[pos]
        props, stop = [], pos + props_len
        while pos < stop:
            code = chr(data[pos])
            pos += 1
            scalar = {"C": "<?", "Y": "<h", "I": "<i", "L": "<q", "F": "<f", "D": "<d"}.get(code)
            if scalar:
                props.append(struct.unpack_from(scalar, data, pos)[0])
                pos += struct.calcsize(scalar)
            elif code in "SR":
                (n,) = struct.unpack_from("<I", data, pos)
                props.append(data[pos + 4 : pos + 4 + n])
                pos += 4 + n
            else:
                count, encoding, n = struct.unpack_from("<III", data, pos)
                assert encoding == 0
                dtype = {"b": "<u1", "i": "<i4", "l": "<i8", "f": "<f4", "d": "<f8"}[code]
                props.append(np.frombuffer(data, dtype=dtype, count=count, offset=pos + 12))
                pos += 12 + n
        assert pos == stop, f"{name}: property bytes do not add up"
        children = []
        if pos < end:
            while True:
                child, pos = record(pos)
                if child is None:
                    break
                children.append(child)
        assert pos == end, f"{name}: the record does not end at its end offset"
        return (name, props, children), pos

    top, pos = [], 27
    while True:
        rec, pos = record(pos)
        if rec is None:
            break
        top.append(rec)
    assert data[-16:] == b"\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b"
    assert len(data) - pos >= 16 + 4 + 4 + 120 + 16 and (len(data) - 136 - 4) % 16 == 0
    return top


def _find(records, name):
    return [r for r in records if r[0] == name]


def _global_settings(top) -> dict:
    (gs,) = _find(top, "GlobalSettings")
    (p70,) = _find(gs[2], "Properties70")
    return {p[1][0].decode(): p[1][4] for p in p70[2]}


def test_records_rate_unit_axes_and_metadata(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh)
    keys = _keys(motion, 30)
    out = tmp_path / "walk.fbx"
    export(motion, keys, out)
    top = _walk(out.read_bytes())
    assert struct.unpack_from("<I", out.read_bytes(), 23)[0] == 7400
    gs = _global_settings(top)
    assert gs["CustomFrameRate"] == pytest.approx(motion.fps, rel=1e-12)
    assert gs["TimeMode"] == 14  # eCustom: 120.00048 fps is not FBX's 120
    assert gs["UnitScaleFactor"] == 1.0  # centimetres
    assert (gs["UpAxis"], gs["UpAxisSign"], gs["FrontAxis"], gs["CoordAxis"]) == (1, 1, 2, 0)
    (objects,) = _find(top, "Objects")
    curves = _find(objects[2], "AnimationCurve")
    times = np.rint((keys - keys[0]) * motion.frame_time * KTIME_PER_SECOND)
    for c in curves:
        (kt,) = _find(c[2], "KeyTime")
        np.testing.assert_array_equal(kt[1][0], times)
        (refcount,) = _find(c[2], "KeyAttrRefCount")
        assert refcount[1][0].tolist() == [len(keys)]
    # 31 joints with three rotation curves, the root's three translation curves
    assert len(curves) == 31 * 3 + 3
    (stack,) = _find(objects[2], "AnimationStack")
    user = {p[1][0].decode(): p[1][-1] for p in _find(stack[2], "Properties70")[0][2]}
    meta = json.loads(user["keyposes"])
    assert meta["keys"] == keys.tolist() and meta["written_in"] == "centimetres"
    # the same keys give the same bytes (no clock in the file)
    export(motion, keys, tmp_path / "again.fbx")
    assert (tmp_path / "again.fbx").read_bytes() == out.read_bytes()


def test_standard_rate_gets_its_time_mode(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh).replace(frame_time=1 / 30)
    export(motion, [1, 50, 100], tmp_path / "a.fbx")
    gs = _global_settings(_walk((tmp_path / "a.fbx").read_bytes()))
    assert gs["TimeMode"] == 6 and gs["CustomFrameRate"] == pytest.approx(30.0)


# ---------------------------------------------------------------- read back by ufbx


def _ufbx(path, fps, names):
    pytest.importorskip("pufbx")
    return ufbx_eval.read(path, fps, names)


def _node_names(kp):
    """The joints, then the ``_end`` leaves, as the exporter names them (no clashes in these clips)."""
    return list(kp.names) + [f"{kp.names[j]}_end" for j, _ in kp.end_sites]


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: "02_01_walk" if p is None else p.name)
def test_ufbx_reads_the_keys_and_plays_the_channel_rebuild(path, sample_bvh, tmp_path):
    motion = _clip(path, sample_bvh)
    keys = _keys(motion, max(2, int(round(motion.fps / 8))))
    out = tmp_path / "keys.fbx"
    summary = export(motion, keys, out)
    skel = motion.skeleton
    n = skel.n_joints
    kp = key_poses(motion, keys)
    u = _ufbx(out, motion.fps, _node_names(kp))
    # the skeleton: names (checked by ufbx_eval.read), parents, limb nodes, each joint's own rotation order
    assert all(u["bone"])
    np.testing.assert_array_equal(u["parents"][:n], skel.parents)
    assert u["orders"][:n] == [fbx_order(skel.rotation_order(j)) if skel.rotation_order(j) else "XYZ" for j in range(n)]
    np.testing.assert_allclose(u["rest_t"][:n], skel.offsets * motion.cm_per_unit, atol=1e-9)
    # one linear key per key pose on every curve, at the key's time
    times = kp.times
    n_rot = sum(len(skel.rotation_order(j)) for j in range(n))
    assert len(u["curves"]) == n_rot + 3 * int(kp.translates.sum())
    for k in u["curves"]:
        np.testing.assert_allclose(k["time"], times, atol=1e-9)
        assert (k["interpolation"] == 2).all()  # UFBX_INTERPOLATION_LINEAR
    assert u["stack_times"] == pytest.approx((0.0, times[-1]), abs=1e-9)
    # the key values: each joint's local rotation and translation at every key
    for j in range(n):
        if not (kp.rotates[j] or kp.translates[j]):
            continue
        rt, rv, tt, tv = u["at_keys"][j]
        if kp.rotates[j]:
            np.testing.assert_allclose(rt, times, atol=1e-9)
            dot = np.abs(np.sum(rv * kp.rotations[:, j], axis=-1))
            assert dot.min() > 1 - 1e-9, f"{kp.names[j]}: rotations at the keys differ"
        if kp.translates[j]:
            np.testing.assert_allclose(tt, times, atol=1e-9)
            np.testing.assert_allclose(tv, kp.translations[:, j] * 100.0, atol=1e-3)
    # what ufbx plays at every frame: the channel (Euler) rebuild; at the keys: the original
    rows = kp.key_rows
    played = ufbx_eval.world_positions_cm(u, np.arange(kp.n_span) * motion.frame_time)[:, :n]
    euler = euler_played_positions(motion, kp)
    gap = np.linalg.norm(played - euler, axis=-1).max()
    assert gap < 0.01, f"ufbx plays {gap:.4f} cm away from keyposes' channel rebuild"
    span = motion.frames(int(keys[0]), int(keys[-1]) + 1)
    linear = keyposes.kinematics.joint_positions(span, reconstruct(span, rows, mode="linear").values)
    assert np.abs(euler - linear * motion.cm_per_unit).max() < 1e-6
    orig = _original_cm(motion, keys)
    key_err = np.linalg.norm(played[rows] - orig[rows], axis=-1).max()
    assert key_err < 0.01, f"ufbx's key poses are {key_err:.4f} cm from the file's"
    # the error the export reports is the error of what ufbx plays
    err = np.linalg.norm(played - orig, axis=-1)
    assert summary["played_position_max_cm"] == pytest.approx(err.max(), abs=0.01)
    assert summary["fbx_vs_slerp_max_cm"] >= 0.0


def _wrapping_motion(n_frames=61):
    """Two joints; the child's Z channel turns from 150 to 270 degrees, stored wrapped to (-180, 180]."""
    skel = Skeleton(
        names=("root", "arm"),
        parents=np.array([-1, 0]),
        offsets=np.array([[0, 0, 0], [0, 10, 0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ),
        end_sites=((1, np.array([0.0, 30.0, 0.0])),),
    )
    z = np.linspace(150.0, 270.0, n_frames)
    values = np.zeros((n_frames, 9))
    values[:, 6] = (z + 180.0) % 360.0 - 180.0
    values[:, 7] = 10.0
    return Motion(values=values, frame_time=1 / 30, skeleton=skel, length_unit="cm", cm_per_unit=1.0)


def test_curves_are_continuous_where_the_file_wraps(tmp_path):
    motion = _wrapping_motion()
    keys = np.array([0, 20, 40, 60])
    out = tmp_path / "wrap.fbx"
    summary = export(motion, keys, out)
    (objects,) = _find(_walk(out.read_bytes()), "Objects")
    values = [_find(c[2], "KeyValueFloat")[0][1][0] for c in _find(objects[2], "AnimationCurve")]
    z = [v for v in values if v[0] == pytest.approx(150.0)]
    assert len(z) == 1 and np.all(np.diff(z[0]) > 0) and z[0][-1] == pytest.approx(270.0), z
    # played along the way the arm turned, not back through 0: within float32 of the clip
    assert summary["played_position_max_cm"] < 0.01
    u = _ufbx(out, motion.fps, ["root", "arm", "arm_end"])
    played = ufbx_eval.world_positions_cm(u, np.arange(61) / 30.0)[:, :2]
    orig = _original_cm(motion, keys)
    assert np.linalg.norm(played - orig, axis=-1).max() < 0.01


# ---------------------------------------------------------------- what cannot be written


def test_markers_and_cubic_refused_before_anything_is_written(shared_data, sample_bvh, tmp_path, capsys):
    from keyposes.cli import main

    c3d = shared_data / "c3d" / "walkingOptiTrack.c3d"
    with pytest.raises(SettingsError, match="FBX export writes a skeleton.*marker data"):
        export(keyposes.read(c3d), [0, 10], tmp_path / "m.fbx")
    with pytest.raises(SettingsError, match="linear keys only"):
        export(keyposes.read(sample_bvh), [1, 10], tmp_path / "c.fbx", interpolation="cubic")
    assert main(["export", str(c3d), "--method", "uniform", "--keys", "5", "-o", str(tmp_path / "m.fbx")]) == 2
    err = capsys.readouterr().err
    assert "marker data" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_export_fbx(sample_bvh, tmp_path, capsys):
    from keyposes.cli import main

    out = tmp_path / "walk.fbx"
    assert main(["export", str(sample_bvh), "--method", "uniform", "--keys", "6", "-o", str(out), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["export"]["export_format"] == "fbx" and record["export"]["n_keys"] == 6
    assert record["export"]["fbx_vs_slerp_max_cm"] > 0 and out.stat().st_size > 0
    top = _walk(out.read_bytes())
    (objects,) = _find(top, "Objects")
    assert {len(_find(c[2], "KeyTime")[0][1][0]) for c in _find(objects[2], "AnimationCurve")} == {6}


def test_fbx_needs_no_optional_package(sample_bvh, tmp_path, monkeypatch):
    for module in ("pygltflib", "pxr"):
        monkeypatch.setitem(sys.modules, module, None)
    export(keyposes.read(sample_bvh), [1, 100, 343], tmp_path / "a.fbx")
    assert (tmp_path / "a.fbx").stat().st_size > 0


def _slerp_turn_bvh(path):
    """A BVH whose arm turns along the slerp path between two rotations 100 and 80 degrees apart:
    two keys rebuild it exactly by slerp, while its Euler channels interpolated linearly do not."""
    from keyposes.io.bvh import write_bvh
    from keyposes.rotations import euler_to_quat, quat_to_euler, slerp

    n = 61
    skel = Skeleton(
        names=("root", "arm", "hand"),
        parents=np.array([-1, 0, 1]),
        offsets=np.array([[0, 0, 0], [0, 10, 0], [0, 30, 0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ),
        end_sites=((2, np.array([0.0, 5.0, 0.0])),),
    )
    q = slerp(
        np.tile([1.0, 0, 0, 0], (n, 1)),
        np.tile(euler_to_quat(np.array([100.0, 80.0, 0.0]), "ZXY"), (n, 1)),
        np.linspace(0, 1, n),
    )
    values = np.zeros((n, 12))
    values[:, 1] = 100.0
    values[:, 6:9] = quat_to_euler(q, "ZXY")
    write_bvh(Motion(values=values, frame_time=1 / 30, skeleton=skel, length_unit="cm", cm_per_unit=1.0), path)
    return path


def test_cli_warns_where_fbx_plays_over_the_budget(tmp_path, capsys):
    from keyposes.cli import main

    bvh = _slerp_turn_bvh(tmp_path / "turn.bvh")
    common = ["export", str(bvh), "--length-unit", "cm", "--max-error", "0.5", "--json"]
    assert main([*common, "--method", "uniform", "--rebuild", "slerp", "-o", str(tmp_path / "slerp.fbx")]) == 0
    captured = capsys.readouterr()
    record = json.loads(captured.out)
    assert record["n_keys"] == 2 and record["errors"]["position_max_cm"] < 1e-6  # slerp: exact
    assert record["export"]["played_position_max_cm"] > 1.0  # FBX: Euler curves
    warning = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warning) == 1 and "over the 0.5 cm budget" in warning[0] and "--rebuild euler" in warning[0]
    # keys chosen on the channel (Euler) rebuild hold in FBX, and nothing is said: that is the
    # default for an .fbx, and what --rebuild linear (its older name) also gives
    for rebuild in ([], ["--rebuild", "linear"]):
        for method in ("uniform", "optimal"):
            assert main([*common, "--method", method, *rebuild, "-o", str(tmp_path / "euler.fbx")]) == 0
            captured = capsys.readouterr()
            record = json.loads(captured.out)
            assert record["export"]["played_position_max_cm"] <= 0.5, (method, rebuild)
            assert record["n_keys"] > 2 and "warning" not in captured.err
            if not rebuild:
                assert record["export"]["played_rebuild"] == "euler"


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: "02_01_walk" if p is None else p.name)
def test_keyposes_reads_its_fbx_back(path, sample_bvh, tmp_path):
    """keyposes' own FBX reader gives back the key poses at the keys and the Euler playback between."""
    pytest.importorskip("keyposes.io.fbx", reason="the FBX reader is not in this build")
    pytest.importorskip("pufbx")
    from keyposes.kinematics import joint_positions

    motion = _clip(path, sample_bvh)
    keys = _keys(motion, max(2, int(round(motion.fps / 8))))
    out = tmp_path / "keys.fbx"
    export(motion, keys, out)
    back = keyposes.read(out)
    kp = key_poses(motion, keys)
    assert back.format == "fbx" and back.n_frames == kp.n_span
    assert back.fps == pytest.approx(motion.fps, rel=1e-9)
    names = list(back.skeleton.names)
    assert set(kp.names) <= set(names)
    cols = [names.index(name) for name in kp.names]
    played = joint_positions(back)[:, cols] * back.cm_per_unit
    rows = kp.key_rows
    orig = _original_cm(motion, keys)
    at_keys = np.linalg.norm(played[rows] - orig[rows], axis=-1).max()
    assert at_keys < 0.01, f"the key poses read back are {at_keys:.4f} cm from the file's"
    between = np.linalg.norm(played - euler_played_positions(motion, kp), axis=-1).max()
    assert between < 0.01, f"the frames read back are {between:.4f} cm from the FBX's Euler playback"
