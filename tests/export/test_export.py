"""glTF and USD export: read back with pygltflib / usd-core and the Khronos validator.

Every check plays the written file back independently of the exporter's own code (the
accessors are decoded here, the animation is evaluated here with slerp and the Hermite
formula of the glTF specification) and compares the result with keyposes' rebuild.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, shared_bvh_files

import keyposes
from keyposes.errors import MissingExtraError, OutputError, SettingsError
from keyposes.exporters import export, played_positions
from keyposes.exporters._pose import key_poses, safe_names
from keyposes.exporters._tangents import evaluate_cubic, fit_tangents, hermite_basis
from keyposes.kinematics import joint_positions
from keyposes.reconstruction import reconstruct
from keyposes.rotations import quat_mul, quat_rotate, slerp

pygltflib = pytest.importorskip("pygltflib")

VALIDATOR = REPO / "tools" / "validate_gltf.mjs"
VALIDATOR_MODULE = REPO / "tools" / "gltf_validator" / "node_modules" / "gltf-validator"


def _keys(motion, step: int, seed: int = 0) -> np.ndarray:
    """Irregular keys about ``step`` frames apart over the frames keyposes uses (T-pose left out)."""
    first = 1 if motion.reference_frame == 0 else 0
    rng = np.random.default_rng(seed)
    inner = np.arange(first + step, motion.n_frames - 1, step) + rng.integers(-step // 3, step // 3 + 1, 1)
    return np.unique(np.r_[first, inner[(inner > first) & (inner < motion.n_frames - 1)], motion.n_frames - 1])


def _rebuild_cm(motion, keys, mode="slerp") -> np.ndarray:
    """keyposes' slerp (or nlerp) rebuild of the frames keys[0] .. keys[-1], world joint positions in cm."""
    span = motion.frames(int(keys[0]), int(keys[-1]) + 1)
    rows = np.asarray(keys) - keys[0]
    return joint_positions(span, reconstruct(span, rows, mode=mode).values) * motion.cm_per_unit


# ---------------------------------------------------------------- glTF read-back


def _load(path: Path):
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob() if path.suffix == ".glb" else gltf.get_data_from_buffer_uri(gltf.buffers[0].uri)
    return gltf, blob


def _accessor(gltf, blob, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    assert acc.componentType == 5126
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    a = np.frombuffer(blob, dtype="<f4", count=acc.count * width, offset=start).astype(np.float64)
    return a.reshape(acc.count, width) if width > 1 else a


def _xyzw_to_wxyz(q):
    return q[..., [3, 0, 1, 2]]


def _play_gltf(path: Path, n_frames: int, frame_time: float, blend: str = "slerp"):
    """World positions (cm) of every node at frames 0 .. n_frames - 1, as an engine plays them
    (``blend="nlerp"``: LINEAR rotations as Blender plays them, each component blended, then normalised)."""
    gltf, blob = _load(path)
    anim = gltf.animations[0]
    n_nodes = len(gltf.nodes)
    t = np.arange(n_frames) * frame_time
    rot = np.tile([1.0, 0, 0, 0], (n_frames, n_nodes, 1))
    tra = np.zeros((n_frames, n_nodes, 3))
    for i, node in enumerate(gltf.nodes):
        if node.translation:
            tra[:, i] = node.translation
        if node.rotation:
            rot[:, i] = _xyzw_to_wxyz(np.asarray(node.rotation))
    inputs = set()
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        inputs.add(s.input)
        times = _accessor(gltf, blob, s.input)
        out = _accessor(gltf, blob, s.output)
        seg = np.clip(np.searchsorted(times, t + 1e-7, side="right") - 1, 0, len(times) - 2)
        a = np.clip((t - times[seg]) / (times[seg + 1] - times[seg]), 0, 1)
        if s.interpolation == "LINEAR":
            v0, v1 = out[seg], out[seg + 1]
            if ch.target.path == "rotation" and blend == "nlerp":
                val = (1 - a)[:, None] * v0 + a[:, None] * v1
                val = _xyzw_to_wxyz(val / np.linalg.norm(val, axis=1, keepdims=True))
            elif ch.target.path == "rotation":
                val = slerp(_xyzw_to_wxyz(v0), _xyzw_to_wxyz(v1), a)
            else:
                val = (1 - a)[:, None] * v0 + a[:, None] * v1
        else:
            assert s.interpolation == "CUBICSPLINE"
            trip = out.reshape(len(times), 3, -1)
            d = (times[seg + 1] - times[seg])[:, None]
            h00, h10, h01, h11 = (h[:, None] for h in hermite_basis(a))
            val = h00 * trip[seg, 1] + d * h10 * trip[seg, 2] + h01 * trip[seg + 1, 1] + d * h11 * trip[seg + 1, 0]
            if ch.target.path == "rotation":
                val = _xyzw_to_wxyz(val / np.linalg.norm(val, axis=1, keepdims=True))
        if ch.target.path == "rotation":
            rot[:, ch.target.node] = val
        else:
            tra[:, ch.target.node] = val
    assert len(inputs) == 1, "every sampler shares the one accessor of key times"
    parent = -np.ones(n_nodes, dtype=int)
    for i, node in enumerate(gltf.nodes):
        for c in node.children or []:
            parent[c] = i
    world_q = np.empty_like(rot)
    world_p = np.empty_like(tra)
    order = []
    todo = list(gltf.scenes[0].nodes)
    while todo:
        i = todo.pop(0)
        order.append(i)
        todo.extend(gltf.nodes[i].children or [])
    for i in order:
        p = parent[i]
        if p < 0:
            world_q[:, i], world_p[:, i] = rot[:, i], tra[:, i]
        else:
            world_q[:, i] = quat_mul(world_q[:, p], rot[:, i])
            world_p[:, i] = world_p[:, p] + quat_rotate(world_q[:, p], tra[:, i])
    return gltf, blob, world_p * 100.0


def test_gltf_for_blender_plays_the_nlerp_rebuild_and_counts_its_floats(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh)
    keys = _keys(motion, 25)
    out = tmp_path / "walk.glb"
    fields = export(motion, keys, out, target="blender")
    assert fields["played_rebuild"] == "nlerp" and fields["target"] == "blender"
    gltf, blob, played = _play_gltf(out, int(keys[-1] - keys[0] + 1), motion.frame_time, blend="nlerp")
    want = _rebuild_cm(motion, keys, mode="nlerp")
    n_j = want.shape[1]
    np.testing.assert_allclose(played[:, :n_j], want, atol=0.01)
    err = np.linalg.norm(want - _rebuild_cm(motion, np.arange(keys[0], keys[-1] + 1)), axis=-1)
    assert fields["played_position_max_cm"] == pytest.approx(err.max(), abs=1e-6)
    # the same keys played by slerp differ between keys: the target changes what is reported
    slerp_fields = export(motion, keys, tmp_path / "spec.glb")
    assert slerp_fields["played_rebuild"] == "slerp"
    assert abs(slerp_fields["played_position_max_cm"] - fields["played_position_max_cm"]) > 1e-4
    assert gltf.scenes[0].extras["keyposes"]["target"] == "blender"
    # stored floats: the key times once, and every sampler output
    anim = gltf.animations[0]
    accessors = {anim.samplers[0].input} | {s.output for s in anim.samplers}
    floats = sum(
        gltf.accessors[i].count * {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[gltf.accessors[i].type] for i in accessors
    )
    assert fields["stored_floats"] == floats == len(keys) * (1 + 4 * n_j + 3)
    cubic = export(motion, keys, tmp_path / "cubic.glb", interpolation="cubic", target="blender")
    assert cubic["stored_floats"] == len(keys) * (1 + 3 * (4 * n_j + 3))
    assert "tangents" in cubic["warning"] and "warning" not in fields


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_linear_plays_keyposes_rebuild(sample_bvh, tmp_path, suffix):
    motion = keyposes.read(sample_bvh)
    keys = _keys(motion, 17)
    out = tmp_path / f"walk{suffix}"
    summary = export(motion, keys, out)
    gltf, blob, played = _play_gltf(out, int(keys[-1] - keys[0] + 1), motion.frame_time)
    ref = _rebuild_cm(motion, keys)
    n = motion.skeleton.n_joints
    err = np.linalg.norm(played[:, :n] - ref, axis=-1)
    assert err.max() < 0.01, f"glTF playback differs from keyposes' rebuild by {err.max():.4f} cm"
    # the key times are the keys, and only the keys
    times = _accessor(gltf, blob, gltf.animations[0].samplers[0].input)
    np.testing.assert_allclose(times / motion.frame_time + keys[0], keys, atol=1e-3)
    extras = gltf.scenes[0].extras["keyposes"]
    assert extras["keys"] == [int(k) for k in keys] and extras["fps"] == pytest.approx(motion.fps)
    # the error reported is the error of what is played
    orig = joint_positions(motion.frames(int(keys[0]), int(keys[-1]) + 1)) * motion.cm_per_unit
    assert summary["played_position_max_cm"] == pytest.approx(np.linalg.norm(ref - orig, axis=-1).max(), abs=1e-6)
    # unit quaternions, sign-continuous from key to key
    for s, ch in zip(gltf.animations[0].samplers, gltf.animations[0].channels, strict=True):
        if ch.target.path == "rotation":
            q = _accessor(gltf, blob, s.output)
            np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
            assert np.all(np.sum(q[1:] * q[:-1], axis=1) >= 0)
    # rest offsets in metres, names kept
    assert [nd.name for nd in gltf.nodes[:n]] == list(motion.skeleton.names)
    np.testing.assert_allclose(
        gltf.nodes[1].translation, motion.skeleton.offsets[1] * motion.cm_per_unit / 100, rtol=1e-6
    )


def test_gltf_cubic_plays_the_fitted_spline_and_beats_linear(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh)
    keys = _keys(motion, 25)
    out = tmp_path / "walk.glb"
    summary = export(motion, keys, out, interpolation="cubic")
    gltf, blob, played = _play_gltf(out, int(keys[-1] - keys[0] + 1), motion.frame_time)
    n = motion.skeleton.n_joints
    expected = played_positions(key_poses(motion, keys), "cubic")
    assert np.abs(played[:, :n] - expected).max() < 0.01
    orig = joint_positions(motion.frames(int(keys[0]), int(keys[-1]) + 1)) * motion.cm_per_unit
    cubic_err = np.linalg.norm(played[:, :n] - orig, axis=-1)
    linear_err = np.linalg.norm(_rebuild_cm(motion, keys) - orig, axis=-1)
    assert summary["played_position_max_cm"] == pytest.approx(cubic_err.max(), abs=0.01)
    assert cubic_err.mean() < 0.5 * linear_err.mean()
    assert all(s.interpolation == "CUBICSPLINE" for s in gltf.animations[0].samplers)


def test_tangent_fit_is_exact_on_a_cubic_and_linear_on_a_line():
    t = np.arange(31) / 30.0
    keys = np.array([0, 10, 30])
    cubic = np.stack([t**3 - t, 2 * t], axis=1)
    a, b = fit_tangents(keys, cubic, 1 / 30.0)
    played = evaluate_cubic(t[keys], cubic[keys], a, b, t)
    np.testing.assert_allclose(played, cubic, atol=1e-9)
    line = np.stack([3 * t + 1], axis=1)
    a, b = fit_tangents(np.array([0, 1, 30]), line, 1 / 30.0)  # a segment without inside frames
    np.testing.assert_allclose(a, 3.0, atol=1e-9)
    np.testing.assert_allclose(b, 3.0, atol=1e-9)


def test_markers_export_as_animated_nodes(shared_data, tmp_path):
    from keyposes.features import make_clip
    from keyposes.reconstruction import interpolate

    motion = keyposes.read(shared_data / "c3d" / "walkingOptiTrack.c3d")
    keys = _keys(motion, 40)
    out = tmp_path / "markers.glb"
    export(motion, keys, out)
    gltf, blob, played = _play_gltf(out, int(keys[-1] - keys[0] + 1), motion.frame_time)
    assert gltf.skins == [] and gltf.nodes[0].name == "markers"
    clip = make_clip(motion, start=int(keys[0]), stop=int(keys[-1]) + 1)
    ref = interpolate(clip.positions, keys - keys[0])
    assert np.abs(played[:, 1:] - ref).max() < 0.01
    assert [nd.name for nd in gltf.nodes[1:]] == list(motion.markers)
    with pytest.raises(SettingsError, match="no skeleton|has none"):
        export(motion, keys, tmp_path / "markers.usda")


def test_names_made_safe():
    assert safe_names(["a", "a", "", "b\x01c"]) == ("a", "a_2", "joint2", "b_c")
    assert safe_names(["1x", "a:b"], identifier=True) == ("_1x", "a_b")


# ---------------------------------------------------------------- USD read-back


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_usd_plays_keyposes_rebuild(sample_bvh, tmp_path, suffix):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdSkel

    motion = keyposes.read(sample_bvh)
    keys = _keys(motion, 23)
    out = tmp_path / f"walk{suffix}"
    export(motion, keys, out)
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == pytest.approx(motion.fps)
    assert stage.GetFramesPerSecond() == pytest.approx(motion.fps)
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == "Y"
    skel = UsdSkel.Skeleton(stage.GetDefaultPrim().GetChild("Skeleton"))
    anim = UsdSkel.Animation(skel.GetPrim().GetChild("Animation"))
    rows = keys - keys[0]
    for attr in (anim.GetRotationsAttr(), anim.GetTranslationsAttr()):
        np.testing.assert_array_equal(attr.GetTimeSamples(), rows)
    query = UsdSkel.Cache().GetSkelQuery(skel)
    n = motion.skeleton.n_joints
    played = np.empty((int(rows[-1]) + 1, n, 3))
    for r in range(played.shape[0]):
        xf = query.ComputeJointSkelTransforms(Usd.TimeCode(r))
        played[r] = [tuple(xf[j].ExtractTranslation()) for j in range(n)]
    err = np.linalg.norm(played * 100.0 - _rebuild_cm(motion, keys), axis=-1)
    assert err.max() < 0.01, f"USD playback differs from keyposes' rebuild by {err.max():.4f} cm"
    data = stage.GetRootLayer().customLayerData["keyposes"]
    assert list(data["keys"]) == [int(k) for k in keys]
    with pytest.raises(SettingsError, match="linearly only"):
        export(motion, keys, tmp_path / f"c{suffix}", interpolation="cubic")


# ---------------------------------------------------------------- the Khronos validator


def _validate(paths) -> list[dict]:
    if shutil.which("node") is None:
        pytest.skip("node is absent")
    if not VALIDATOR_MODULE.is_dir():
        pytest.skip("the glTF validator is not installed (cd tools/gltf_validator && npm install)")
    proc = subprocess.run(["node", str(VALIDATOR), *map(str, paths)], capture_output=True, text=True, timeout=600)
    reports = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    assert len(reports) == len(paths), proc.stderr
    return reports


@pytest.mark.parametrize("bvh", shared_bvh_files(), ids=lambda p: p.name)
def test_validator_passes_every_shared_bvh(bvh, tmp_path):
    motion = keyposes.read(bvh)
    keys = _keys(motion, max(4, int(round(motion.fps / 4))))
    files = [tmp_path / "linear.glb", tmp_path / "cubic.gltf"]
    export(motion, keys, files[0])
    export(motion, keys, files[1], interpolation="cubic")
    for report in _validate(files):
        assert report["errors"] == 0 and report["warnings"] == 0, report["issues"][:5]


def test_validator_passes_markers(shared_data, tmp_path):
    motion = keyposes.read(shared_data / "c3d" / "walkingOptiTrack.c3d")
    out = tmp_path / "markers.glb"
    export(motion, _keys(motion, 40), out)
    (report,) = _validate([out])
    assert report["errors"] == 0 and report["warnings"] == 0


# ---------------------------------------------------------------- bad input


def test_unknown_suffix_and_no_file(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh)
    with pytest.raises(SettingsError, match="unknown export type '.abc'"):
        export(motion, [1, 10], tmp_path / "a.abc")
    assert list(tmp_path.iterdir()) == []


def test_unwritable_target_leaves_nothing(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError, match="is a file, not a folder"):
        export(motion, [1, 10], tmp_path / "file" / "a.glb")
    with pytest.raises(OSError, match="does not exist"):
        export(motion, [1, 10], tmp_path / "missing" / "a.usdc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_never_overwrites_the_input(sample_bvh, tmp_path):
    motion = keyposes.read(sample_bvh).replace(source=str(tmp_path / "same.glb"))
    (tmp_path / "same.glb").write_bytes(b"original")
    with pytest.raises(OutputError, match="refusing to overwrite"):
        export(motion, [1, 10], tmp_path / "same.glb")
    assert (tmp_path / "same.glb").read_bytes() == b"original"


def test_missing_optional_dependency_names_the_extra(sample_bvh, tmp_path, monkeypatch):
    motion = keyposes.read(sample_bvh)
    monkeypatch.setitem(sys.modules, "pygltflib", None)  # import raises ImportError
    with pytest.raises(MissingExtraError, match=r"needs pygltflib.*pip install 'keyposes\[export\]'"):
        export(motion, [1, 10], tmp_path / "a.glb")
    monkeypatch.setitem(sys.modules, "pxr", None)
    with pytest.raises(MissingExtraError, match=r"needs usd-core"):
        export(motion, [1, 10], tmp_path / "a.usda")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("keys,match", [([5], "at least two"), ([3, 2], "sorted"), ([0, 99999], "file frame")])
def test_bad_keys(sample_bvh, tmp_path, keys, match):
    with pytest.raises(ValueError, match=match):
        export(keyposes.read(sample_bvh), keys, tmp_path / "a.glb")


def test_cli_export_and_extract_export(sample_bvh, tmp_path, capsys):
    from keyposes.cli import main

    out = tmp_path / "a.glb"
    assert (
        main(
            [
                "export",
                str(sample_bvh),
                "--method",
                "uniform",
                "--keys",
                "5",
                "-o",
                str(out),
                "--json",
                "--interpolation",
                "cubic",
            ]
        )
        == 0
    )
    record = json.loads(capsys.readouterr().out)
    assert record["export"]["export_format"] == "glb" and record["export"]["interpolation"] == "cubic"
    assert record["export"]["n_keys"] == 5 and out.stat().st_size > 0
    usd = tmp_path / "b.usda"
    assert main(["extract", str(sample_bvh), "--method", "uniform", "--keys", "4", "--export", str(usd)]) == 0
    assert "wrote " + str(usd) in capsys.readouterr().err and usd.exists()


@pytest.mark.parametrize(
    "target,code,match",
    [
        ("a.abc", 2, "unknown export type"),
        ("missing/a.glb", 1, "does not exist"),
    ],
)
def test_cli_export_refuses_before_any_work(sample_bvh, tmp_path, capsys, target, code, match):
    from keyposes.cli import main

    assert main(["export", str(sample_bvh), "--method", "uniform", "--keys", "5", "-o", str(tmp_path / target)]) == code
    captured = capsys.readouterr()
    assert match in captured.err and captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert list(tmp_path.rglob("*")) == []
