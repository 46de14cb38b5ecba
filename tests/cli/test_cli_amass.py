"""AMASS files on the command line: info, extract, compare, export, convert and batch over a
folder of synthetic ``.npz`` motions, with and without ``--body-model``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import keyposes as kp
from keyposes.cli import main
from keyposes.clip import NO_POSITIONS

from builders import write_amass, write_body_model


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def amass(tmp_path):
    """A small AMASS-like collection: two subjects, SMPL+H motions, a shape.npz per subject."""
    root = tmp_path / "AMASS" / "CMU"
    for k, subject in enumerate(("01", "02")):
        (root / subject).mkdir(parents=True)
        for take in range(2):
            write_amass(root / subject / f"{subject}_0{take + 1}_poses.npz", n_frames=70 + 10 * take, seed=k * 2 + take)
        np.savez(root / subject / "shape.npz", betas=np.zeros(16), gender=np.array("male"))
    model = tmp_path / "model.npz"
    write_body_model(model)
    return root, model


def test_info_names_the_layout_and_where_the_bones_come_from(capsys, amass):
    root, model = amass
    clip = root / "01" / "01_01_poses.npz"
    code, out, _ = run(capsys, "info", clip)
    assert code == 0 and "amass, 70 frames at 60 fps" in out and "SMPL+H, female, no body model given" in out
    code, out, _ = run(capsys, "info", clip, "--body-model", model, "--json")
    (rec,) = json.loads(out)
    assert code == 0 and rec["n_joints"] == 52 and rec["meta"]["body_model"] == str(model)
    code, out, _ = run(capsys, "info", root, "--json")  # a folder: the motions, not the shape.npz files
    assert code == 0 and sorted(r["path"].rsplit("/", 1)[1] for r in json.loads(out)) == [
        "01_01_poses.npz",
        "01_02_poses.npz",
        "02_01_poses.npz",
        "02_02_poses.npz",
    ]


def test_extract_with_a_body_model_reports_cm_and_writes_a_y_up_bvh(capsys, amass, tmp_path):
    root, model = amass
    clip = root / "01" / "01_01_poses.npz"
    out = tmp_path / "out"
    code, stdout, err = run(
        capsys,
        "extract",
        clip,
        "--body-model",
        model,
        "--method",
        "optimal",
        "--keys",
        "8",
        "--out",
        out,
        "--bvh",
        "--json",
    )
    assert code == 0, err
    rec = json.loads(stdout)
    assert rec["format"] == "amass" and rec["n_keys"] == 8 and rec["errors"]["position_max_cm"] > 0
    bvh = kp.read(out / "01_01_poses.rebuilt.bvh", length_unit="m")
    assert bvh.n_frames == 70
    heights = kp.kinematics.joint_positions(bvh)[..., 1]
    assert heights.max() > 1.2  # standing up along y


def test_extract_without_a_body_model_says_so_in_one_line(capsys, amass):
    root, _ = amass
    clip = root / "01" / "01_01_poses.npz"
    code, out, err = run(capsys, "extract", clip, "--features", "quaternions", "--method", "greedy", "--keys", "6")
    assert code == 0, err
    assert out.count(NO_POSITIONS) == 1
    code, out, _ = run(
        capsys, "extract", clip, "--features", "quaternions", "--method", "greedy", "--keys", "6", "--json"
    )
    rec = json.loads(out)
    assert rec["errors"]["position_max_cm"] is None and rec["errors"]["position_max_joint"] is None
    code, _, err = run(capsys, "extract", clip, "--features", "positions", "--method", "greedy", "--keys", "6")
    assert code == 2 and "--body-model" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "export", clip, "-o", root / "k.glb", "--method", "uniform", "--keys", "5")
    assert code == 2 and "no lengths" in err and not (root / "k.glb").exists()


def test_compare_without_a_body_model_blanks_the_cm_columns(capsys, amass):
    root, _ = amass
    code, out, err = run(
        capsys, "compare", root / "02" / "02_01_poses.npz", "--methods", "uniform,greedy,optimal", "--keys", "6"
    )
    assert code == 0, err
    assert f"cm '-': {NO_POSITIONS}." in out


@pytest.mark.parametrize("suffix", [".glb", ".usda"])
def test_export_with_a_body_model(capsys, amass, tmp_path, suffix):
    pytest.importorskip("pygltflib" if suffix == ".glb" else "pxr")
    root, model = amass
    out = tmp_path / f"keys{suffix}"
    code, stdout, err = run(
        capsys,
        "export",
        root / "01" / "01_02_poses.npz",
        "--body-model",
        model,
        "-o",
        out,
        "--method",
        "uniform",
        "--keys",
        "6",
        "--json",
    )
    assert code == 0, err
    rec = json.loads(stdout)
    assert rec["export"]["n_keys"] == 6 and rec["export"]["played_position_max_cm"] > 0 and out.is_file()


def test_convert_to_bvh(capsys, amass, tmp_path):
    root, model = amass
    clip = root / "02" / "02_02_poses.npz"
    out = tmp_path / "c.bvh"
    code, _, err = run(capsys, "convert", clip, "--body-model", model, "-o", out)
    assert code == 0, err
    back, motion = kp.read(out, length_unit="m"), kp.read(clip, body_model=model)
    assert back.n_frames == motion.n_frames and back.skeleton.n_joints == 52
    code, _, err = run(capsys, "convert", clip, "-o", tmp_path / "d.bvh")
    assert code == 2 and "--body-model" in err and not (tmp_path / "d.bvh").exists()


def test_batch_reads_an_amass_folder_as_it_reads_bvh_folders(capsys, amass, tmp_path):
    root, model = amass
    out = tmp_path / "batch"
    code, _, err = run(
        capsys,
        "batch",
        root,
        "--out",
        out,
        "--body-model",
        model,
        "--method",
        "uniform",
        "--rate",
        "0.1",
        "--jobs",
        "1",
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_done"] == 4 and summary["n_failed"] == 0, summary["failed"]
    assert summary["position_max_cm_percentiles"]["50"] > 0
    assert [k["source"].rsplit("/", 1)[1] for k in summary["skipped"]] == ["shape.npz", "shape.npz"]
    args = ("batch", root, "--out", out, "--method", "uniform", "--rate", "0.1", "--jobs", "1")
    # the same run again resumes every clip; a changed model file is a changed input: every clip again
    run(capsys, *args, "--body-model", model, "--resume")
    assert json.loads((out / "summary.json").read_text())["n_resumed"] == 4
    write_body_model(model, seed=5)
    code, _, err = run(capsys, *args, "--body-model", model, "--resume")
    again = json.loads((out / "summary.json").read_text())
    assert code == 0 and again["n_resumed"] == 0 and again["n_done"] == 4
    # another model file is another run's reading options: refused, the folder kept
    other = tmp_path / "other_model.npz"
    write_body_model(other, seed=6)
    code, _, err = run(capsys, *args, "--body-model", other, "--resume")
    assert code == 2 and "reading options" in err


def test_batch_without_a_body_model_keeps_going_and_leaves_cm_out(capsys, amass, tmp_path):
    root, _ = amass
    out = tmp_path / "batch"
    code, _, err = run(
        capsys,
        "batch",
        root,
        "--out",
        out,
        "--method",
        "greedy",
        "--features",
        "quaternions",
        "--rate",
        "0.1",
        "--jobs",
        "1",
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_done"] == 4 and summary["position_max_cm_percentiles"]["50"] is None
    assert summary["mae_percentiles"]["50"] > 0
