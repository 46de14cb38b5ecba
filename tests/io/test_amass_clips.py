"""AMASS clips through the pipeline: keys, records, figures, the report and every export, with
a body model (errors in cm of that body, Z up turned to y up wherever a viewer looks) and
without one (keys in rotation space, position errors null and said so in one line)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import keyposes as kp
from keyposes import body as geometry
from keyposes.axes import y_up_motion
from keyposes.clip import NO_POSITIONS
from keyposes.comparison import compare
from keyposes.errors import SettingsError
from keyposes.exporters import export
from keyposes.kinematics import joint_positions
from keyposes.outputs import comparison_csv, comparison_table, rebuilt_motion, summary_line
from keyposes.reconstruction import reconstruct
from keyposes.result import Result

from builders import write_amass, write_body_model

UNIFORM = kp.Settings(method="uniform", budget=kp.Budget(n_keys=8))


@pytest.fixture
def clip_files(tmp_path):
    motion, model = tmp_path / "walk_poses.npz", tmp_path / "model.npz"
    write_amass(motion, "SMPL+H", n_frames=120)
    write_body_model(model, "SMPL+H")
    return motion, model


@pytest.fixture
def with_model(clip_files):
    return kp.read(clip_files[0], body_model=clip_files[1])


@pytest.fixture
def without_model(clip_files):
    return kp.read(clip_files[0])


def test_with_a_body_model_errors_are_in_cm_of_that_body(with_model):
    ex = kp.extract(with_model, UNIFORM)
    e = ex.result.errors
    assert e.positions_known and e.position_max_cm > e.position_mean_cm > 0
    # the record's worst joint error is the distance between original and rebuilt positions, cm
    rebuilt = reconstruct(with_model, ex.key_rows, mode="slerp")
    d = np.linalg.norm(joint_positions(rebuilt) - joint_positions(with_model), axis=-1) * 100.0
    assert e.position_max_cm == pytest.approx(d.max(), rel=1e-9)
    assert e.position_max_joint == with_model.skeleton.names[int(np.unravel_index(d.argmax(), d.shape)[1])]


@pytest.mark.parametrize("method", ["uniform", "greedy", "optimal", "quaternion", "curves"])
def test_without_a_body_model_keys_come_from_rotations_and_positions_are_null(without_model, method):
    budget = kp.Budget(n_keys=8) if method != "curves" else kp.Budget()
    extra = {"features": "quaternions"} if method in ("greedy", "optimal", "curves") else {}
    if method == "curves":
        extra["embedding"] = "pca"
    settings = kp.Settings(method=method, budget=budget, **extra)
    ex = kp.extract(without_model, settings)
    e = ex.result.errors
    assert not e.positions_known and e.mae > 0
    assert all(
        getattr(e, f) is None
        for f in ("position_mean_cm", "position_p99_cm", "position_max_cm", "position_max_frame", "position_max_joint")
    )
    record = json.loads(json.dumps(ex.result.to_json()))
    assert record["errors"]["position_max_cm"] is None
    assert Result.from_json(record) == ex.result
    line = summary_line(ex.result)
    assert line.count(NO_POSITIONS) == 1 and " cm " not in line
    assert np.isnan(ex.position_error).all()


def test_channel_features_and_channel_budgets_work_without_a_body_model(without_model):
    ex = kp.extract(without_model, kp.Settings(method="greedy", budget=kp.Budget(max_error=2.0, measure="mae")))
    assert ex.result.errors.mae <= 2.0 and not ex.result.errors.positions_known


@pytest.mark.parametrize(
    "settings, match",
    [
        (kp.Settings(method="greedy", features="positions", budget=kp.Budget(n_keys=5)), "--features positions"),
        (kp.Settings(method="saliency", budget=kp.Budget(n_keys=5)), "method 'saliency' needs joint positions"),
        (kp.Settings(method="greedy", budget=kp.Budget(max_error=3.0)), "error measure position_max_cm"),
    ],
)
def test_what_needs_joint_positions_is_refused_in_one_line(without_model, settings, match):
    with pytest.raises(SettingsError, match=match) as info:
        kp.extract(without_model, settings)
    assert "--body-model" in str(info.value) and "\n" not in str(info.value)


def test_comparison_table_and_csv_leave_the_cm_columns_blank(without_model):
    cmp = compare(
        without_model, methods=["uniform", "greedy"], embeddings=[], settings=kp.Settings(budget=kp.Budget(n_keys=6))
    )
    table = comparison_table([cmp])
    assert f"cm '-': {NO_POSITIONS}." in table
    rows = [line.split() for line in table.splitlines() if line.strip().startswith(("uniform", "greedy"))]
    # name, keys, stored floats, ratio %, MAE, RMSE, max, then the three cm columns
    assert rows and all(r[7:10] == ["-", "-", "-"] for r in rows)
    csv_rows = comparison_csv([cmp]).splitlines()[1:]
    assert all(",,," in r for r in csv_rows)


def test_a_comparison_without_bone_lengths_leaves_out_the_methods_that_need_them(without_model):
    cmp = compare(
        without_model,
        methods=["uniform", "saliency", "quaternion"],
        embeddings=[],
        settings=kp.Settings(budget=kp.Budget(n_keys=6)),
    )
    assert list(cmp.results) == ["uniform", "quaternion"] and "no bone lengths" in cmp.skipped["saliency"]


def test_turned_to_y_up_every_joint_is_turned(with_model):
    turned = y_up_motion(with_model)
    assert turned.up_axis == "y" and y_up_motion(turned) is turned
    np.testing.assert_allclose(joint_positions(turned), geometry.y_up(joint_positions(with_model), 2), atol=1e-12)
    height = joint_positions(turned)[..., 1]
    assert height.min() > -0.2 and height.max() > 1.2  # standing on the floor, y up


def test_bvh_written_is_y_up_and_reads_back_to_the_same_joints(with_model, tmp_path):
    ex = kp.extract(with_model, UNIFORM)
    rebuilt = rebuilt_motion(ex, with_model)
    out = kp.write(rebuilt, tmp_path / "rebuilt.bvh")
    back = kp.read(out, length_unit="m")
    want = geometry.y_up(joint_positions(rebuilt), 2)
    assert sorted(back.skeleton.names) == sorted(with_model.skeleton.names)  # BVH lists them depth first
    order = [back.skeleton.names.index(name) for name in with_model.skeleton.names]
    np.testing.assert_allclose(joint_positions(back)[:, order], want, atol=1e-9)


def test_exports_refuse_bones_without_lengths(without_model, tmp_path):
    with pytest.raises(SettingsError, match="no lengths"):
        export(without_model, [0, 50, 119], tmp_path / "k.glb")
    assert not (tmp_path / "k.glb").exists()


def _gltf_world_cm(path, n_rows):
    """World joint positions (cm) at the key rows of a linear glTF skeleton export, from
    pygltflib's view of the nodes (translation and rotation samples)."""
    pygltflib = pytest.importorskip("pygltflib")
    from keyposes.rotations import quat_mul, quat_rotate

    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()

    def acc(i):
        a = g.accessors[i]
        v = g.bufferViews[a.bufferView]
        w = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
        out = np.frombuffer(blob, "<f4", a.count * w, (v.byteOffset or 0) + (a.byteOffset or 0)).astype(float)
        return out.reshape(a.count, w)

    n = len(g.nodes)
    rot = np.tile([1.0, 0, 0, 0], (n_rows, n, 1))
    tra = np.array([[node.translation or [0.0, 0, 0] for node in g.nodes]] * n_rows, dtype=float)
    for ch in g.animations[0].channels:
        out = acc(g.animations[0].samplers[ch.sampler].output)
        if ch.target.path == "rotation":
            rot[:, ch.target.node] = out[:, [3, 0, 1, 2]]
        else:
            tra[:, ch.target.node] = out
    parent = -np.ones(n, dtype=int)
    for i, node in enumerate(g.nodes):
        for c in node.children or []:
            parent[c] = i
    wq, wp = rot.copy(), tra.copy()
    for i in range(n):  # parents come first in keyposes' node order
        if parent[i] >= 0:
            wq[:, i] = quat_mul(wq[:, parent[i]], rot[:, i])
            wp[:, i] = wp[:, parent[i]] + quat_rotate(wq[:, parent[i]], tra[:, i])
    return {node.name: wp[:, i] * 100.0 for i, node in enumerate(g.nodes)}


def test_gltf_export_is_y_up_and_holds_the_key_poses(with_model, tmp_path):
    keys = np.array([0, 17, 40, 77, 119])
    out = tmp_path / "keys.glb"
    fields = export(with_model, keys, out)
    assert fields["n_keys"] == 5
    world = _gltf_world_cm(out, len(keys))
    want = geometry.y_up(joint_positions(with_model)[keys], 2) * 100.0
    for j, name in enumerate(with_model.skeleton.names):
        np.testing.assert_allclose(world[name], want[:, j], atol=1e-3)  # float32 in the file


def test_usd_export_is_y_up_and_holds_the_key_poses(with_model, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdSkel

    keys = np.array([0, 30, 64, 119])
    out = tmp_path / "keys.usda"
    export(with_model, keys, out)
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    skel = UsdSkel.Skeleton(stage.GetDefaultPrim().GetChild("Skeleton"))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    want = geometry.y_up(joint_positions(with_model)[keys], 2)
    for i, row in enumerate(keys - keys[0]):
        xf = query.ComputeJointSkelTransforms(Usd.TimeCode(float(row)))
        got = np.array([tuple(xf[j].ExtractTranslation()) for j in range(with_model.skeleton.n_joints)])
        np.testing.assert_allclose(got, want[i], atol=1e-5)


def test_figures_and_report_without_positions_say_so_and_do_not_draw_them(without_model, tmp_path):
    pytest.importorskip("matplotlib")
    from keyposes import plot, report

    ex = kp.extract(without_model, kp.Settings(method="greedy", features="quaternions", budget=kp.Budget(n_keys=6)))
    fig = plot.plot_errors(ex)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts if t.get_gid() == "no_positions"]
    assert texts == [NO_POSITIONS]
    with pytest.raises(SettingsError, match="the poses figure draws joint positions"):
        plot.plot_poses(ex)
    html = report.render_report(ex, settings={}, versions={})
    assert "no-positions" in html and 'id="kp-data-' not in html and "Rebuild error" in html


def test_poses_and_player_of_a_z_up_clip_stand_upright(with_model):
    pytest.importorskip("matplotlib")
    from keyposes import plot, report

    ex = kp.extract(with_model, UNIFORM)
    data = report.player_data(ex)
    orig = np.array(data["orig"], dtype=float).reshape(len(data["frames"]), -1, 3) / 10.0  # cm
    assert np.ptp(orig[..., 1], axis=1).min() > 100.0  # a body's height along y, not its depth
    ax = plot.plot_poses(ex)
    segs = np.concatenate([c.get_segments() for c in ax.collections if c.get_gid() == "pose"])
    assert np.ptp(segs[..., 1]) > 100.0


def test_the_khronos_validator_passes_the_gltf_of_an_amass_clip(with_model, tmp_path):
    import shutil
    import subprocess
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    if shutil.which("node") is None or not (repo / "tools" / "gltf_validator" / "node_modules").is_dir():
        pytest.skip("node or the glTF validator (tools/gltf_validator) is absent")
    files = [tmp_path / "linear.glb", tmp_path / "cubic.gltf"]
    export(with_model, [0, 20, 45, 90, 119], files[0])
    export(with_model, [0, 20, 45, 90, 119], files[1], interpolation="cubic")
    proc = subprocess.run(
        ["node", str(repo / "tools" / "validate_gltf.mjs"), *map(str, files)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    reports = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    assert len(reports) == 2, proc.stderr
    for report in reports:
        assert report["errors"] == 0 and report["warnings"] == 0, report["issues"][:5]
