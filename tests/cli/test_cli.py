"""The command line: exit codes, JSON on stdout only, one-line errors, outputs written."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from keyposes.cli import main

INFO_FIELDS = {
    "path",
    "format",
    "n_frames",
    "fps",
    "duration_s",
    "n_joints",
    "n_channels",
    "rotation_orders",
    "length_unit",
    "cm_per_unit",
    "reference_frame",
    "n_markers",
}


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json_on_the_sample(capsys, sample_bvh):
    code, out, _ = run(capsys, "info", sample_bvh, "--json")
    assert code == 0
    (rec,) = json.loads(out)
    assert set(rec) >= INFO_FIELDS
    assert rec["n_frames"] == 344 and rec["n_joints"] == 31 and rec["n_channels"] == 96
    assert rec["rotation_orders"] == ["ZYX"] and rec["length_unit"] == "cmu"
    assert rec["reference_frame"] == 0 and rec["n_markers"] is None
    assert rec["fps"] == pytest.approx(120, rel=1e-3)


EXPECTED = {  # from ../shared/data/README.md
    "cmu/13_29.bvh": (4593, 31, 96, 0),
    "other/cmu_3dsmax_friendly/131_01.bvh": (994, 31, 96, None),
    "other/cmu_daz_friendly/10_01.bvh": (802, 43, 132, 0),
    "other/bandai_namco/dataset-1_walk_normal_001.bvh": (195, 22, 132, None),
    "other/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh": (1064, 23, 72, None),
}


def test_info_json_on_every_shared_file(capsys, shared_data):
    files = sorted(p for p in shared_data.rglob("*") if p.suffix in (".bvh", ".c3d", ".amc"))
    code, out, _ = run(capsys, "info", "--json", *files)
    assert code == 0
    records = {Path(r["path"]).relative_to(shared_data).as_posix(): r for r in json.loads(out)}
    assert len(records) == len(files)
    for rec in records.values():
        assert set(rec) >= INFO_FIELDS
        assert rec["duration_s"] == pytest.approx(rec["n_frames"] / rec["fps"])
    for name, (frames, joints, channels, ref) in EXPECTED.items():
        r = records[name]
        got = (r["n_frames"], r["n_joints"], r["n_channels"], r["reference_frame"])
        assert got == (frames, joints, channels, ref), name
    assert set(records["other/cmu_3dsmax_friendly/131_01.bvh"]["rotation_orders"]) == {"ZYX", "ZXY"}
    c3d = records["c3d/walkingOptiTrack.c3d"]
    assert (c3d["n_frames"], c3d["n_markers"], c3d["n_joints"]) == (3361, 12, None)
    assert c3d["fps"] == pytest.approx(160)
    amc = records["asfamc/01_01.amc"]
    assert amc["format"] == "asfamc" and amc["n_frames"] == 2751


def test_extract_json_prints_only_json_and_writes_outputs(capsys, sample_bvh, tmp_path):
    code, out, err = run(capsys, "extract", sample_bvh, "--embedding", "pca", "--json", "--out", tmp_path, "--bvh")
    assert code == 0
    rec = json.loads(out)  # stdout is one JSON object and nothing else
    for field in (
        "source",
        "n_frames",
        "frames_used",
        "fps",
        "method",
        "embedding",
        "features",
        "params",
        "random_state",
        "keys",
        "n_keys",
        "compression_ratio",
        "errors",
        "seconds",
    ):
        assert field in rec
    assert set(rec["errors"]) >= {"mae", "rmse", "max_abs", "max_abs_frame", "max_abs_channel"}
    saved = json.loads((tmp_path / "02_01_walk.keys.json").read_text())
    assert saved["keys"] == rec["keys"]
    from keyposes.io import read

    rebuilt = read(tmp_path / "02_01_walk.rebuilt.bvh")
    assert rebuilt.n_frames == rec["n_frames"]  # frame for frame as long as the original (issue 12)
    assert "wrote" in err


@pytest.mark.parametrize(
    "argv, code",
    [
        (["extract", "{sample}", "--keys", "1"], 2),
        (["extract", "{sample}", "--keys", "100000", "--method", "uniform"], 2),
        (["extract", "{sample}", "--embedding", "umap"], 2),
        (["extract", "{sample}", "--rate", "1.5"], 2),
        (["extract", "{sample}", "--keys", "5", "--rate", "0.1"], 2),
        (["extract", "{missing}"], 1),
        (["extract", "{bad}"], 1),
        (["info", "{bad}"], 1),
    ],
)
def test_errors_are_one_line_with_the_right_exit_code(capsys, sample_bvh, tmp_path, argv, code):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    fill = {"sample": sample_bvh, "missing": tmp_path / "nope.bvh", "bad": bad}
    got, out, err = run(capsys, *[a.format(**fill) for a in argv])
    assert got == code
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("keyposes: error:"), err
    assert "Traceback" not in err and out == ""


def test_bad_input_through_the_real_entry_point_has_no_traceback(tmp_path):
    bad = tmp_path / "garbage.bvh"
    bad.write_bytes(b"\x00\x01\x02 not a bvh")
    p = subprocess.run([sys.executable, "-m", "keyposes", "info", str(bad)], capture_output=True, text=True)
    assert p.returncode == 1
    assert "Traceback" not in p.stderr and str(bad) in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_convert_asfamc_to_bvh_and_never_over_the_input(capsys, shared_data, tmp_path):
    asf, amc = shared_data / "asfamc" / "01.asf", shared_data / "asfamc" / "01_01.amc"
    out = tmp_path / "01_01.bvh"
    code, _, _ = run(capsys, "convert", asf, amc, "-o", out)
    assert code == 0
    from keyposes.io import read

    assert read(out).n_frames == 2751
    again = tmp_path / "copy.bvh"
    assert run(capsys, "convert", out, "-o", again)[0] == 0
    before = out.read_bytes()
    code, _, err = run(capsys, "convert", out, "-o", out)
    assert code != 0 and out.read_bytes() == before


def test_compare_json_and_csv(capsys, sample_bvh):
    argv = ["compare", sample_bvh, "--methods", "curves,uniform,optimal", "--embeddings", "pca,isomap"]
    code, out, _ = run(capsys, *argv, "--json")
    assert code == 0
    (clip,) = json.loads(out)["clips"]
    assert set(clip["results"]) == {"curves:pca", "curves:isomap", "uniform", "optimal"}
    for r in clip["results"].values():
        assert set(r) >= {
            "keys",
            "mae",
            "rmse",
            "max_abs",
            "position_mean_cm",
            "position_p99_cm",
            "position_max_cm",
            "seconds",
        }
        assert len(r["keys"]) == clip["n_keys"]
    code, out, _ = run(capsys, *argv, "--csv")
    rows = out.strip().splitlines()
    assert code == 0 and rows[0].startswith("source,method") and len(rows) == 5


def test_demo_runs_on_the_bundled_sample(capsys, tmp_path):
    code, out, _ = run(capsys, "demo", "--out", tmp_path / "demo", "--embedding", "pca")
    assert code == 0
    assert (tmp_path / "demo" / "02_01_walk.keys.json").is_file()
    assert (tmp_path / "demo" / "02_01_walk.rebuilt.bvh").is_file()
    assert "keys of 343 frames" in out


def test_batch_reports_bad_files_and_keeps_going(capsys, sample_bvh, tmp_path):
    src = tmp_path / "db"
    (src / "a").mkdir(parents=True)
    (src / "a" / "walk.bvh").write_bytes(sample_bvh.read_bytes())
    (src / "broken.bvh").write_text("HIERARCHY\n")
    out = tmp_path / "out"
    code, stdout, _ = run(capsys, "batch", src, "--out", out, "--method", "uniform", "--rate", "0.05", "--json")
    assert code == 1  # one input was bad
    summary = json.loads(stdout)
    assert summary["n_clips"] == 2 and summary["n_failed"] == 1
    assert "broken.bvh" in summary["failed"][0]["error"]
    assert (out / "a" / "walk.keys.json").is_file()
    assert (out / "summary.csv").read_text().startswith("source,")


def test_plot_writes_each_kind_of_figure(capsys, sample_bvh, tmp_path):
    fast = ["--embedding", "pca", "--embeddings", "pca", "--methods", "curves,uniform,optimal", "--quiet"]
    for kind in ("curves", "manifold", "poses", "errors", "compression", "mae"):
        out = tmp_path / f"{kind}.png"
        code, _, err = run(capsys, "plot", sample_bvh, "--kind", kind, "-o", out, *fast)
        assert code == 0, err
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run(capsys, "plot", sample_bvh, "--kind", "curves", "-o", tmp_path / "x.gif", *fast)
    assert code == 2 and not (tmp_path / "x.gif").exists()


def test_report_is_one_self_contained_file(capsys, sample_bvh, tmp_path):
    out = tmp_path / "report.html"
    code, _, err = run(
        capsys, "report", sample_bvh, "-o", out, "--methods", "curves,uniform,optimal", "--embeddings", "pca", "--quiet"
    )
    assert code == 0, err
    html = out.read_text()
    assert "02_01_walk" in html and "<canvas" in html
    assert "http://" not in html and "https://" not in html


def one_line_error(err):
    lines = err.strip().splitlines()
    return len(lines) == 1 and lines[0].startswith("keyposes: error:") and "Traceback" not in err


def test_outputs_under_a_file_or_in_a_new_folder(capsys, sample_bvh, tmp_path):
    blocker = tmp_path / "in.bvh"
    blocker.write_bytes(sample_bvh.read_bytes())
    code, _, err = run(capsys, "convert", blocker, "-o", blocker / "x.bvh")
    assert code in (1, 2) and one_line_error(err) and ".tmp" not in err
    code, _, err = run(capsys, "extract", blocker, "--method", "uniform", "--keys", "5", "--out", blocker)
    assert code == 2 and one_line_error(err)
    code, _, err = run(capsys, "plot", blocker, "--kind", "curves", "--embedding", "pca", "-o", blocker / "x.png")
    assert code in (1, 2) and one_line_error(err)
    assert run(capsys, "convert", blocker, "-o", tmp_path / "new" / "deeper" / "x.bvh")[0] == 0


def test_a_failing_command_writes_nothing(capsys, shared_data, tmp_path):
    c3d = shared_data / "c3d" / "walkingOptiTrack.c3d"
    out = tmp_path / "ex"
    code, _, err = run(capsys, "extract", c3d, "--method", "uniform", "--keys", "10", "--out", out, "--bvh")
    assert code == 2 and one_line_error(err) and "no skeleton" in err
    assert not any(out.rglob("*"))


def test_marker_data_compares_without_the_rotation_method(capsys, shared_data):
    c3d = shared_data / "c3d" / "walkingOptiTrack.c3d"
    code, out, err = run(capsys, "compare", c3d, "--embeddings", "pca", "--keys", "40", "--json", "--quiet")
    assert code == 0, err
    (clip,) = json.loads(out)["clips"]
    assert "quaternion" not in clip["results"] and "quaternion" in clip["skipped"]
    assert {"uniform", "optimal", "curves:pca"} <= set(clip["results"])


@pytest.mark.parametrize(
    "argv",
    [
        ["compare", "{sample}", "--keys-from", "optimal", "--keys", "5"],
        ["compare", "{sample}", "--methods", "", "--keys", "5"],
        ["compare", "{sample}", "--methods", "uniform,magic", "--keys", "5"],
        ["extract", "{sample}", "--kinds", "foo"],
        ["extract", "{sample}", "--kinds", ""],
        ["extract", "{sample}", "--min-gap", "-1"],
        ["extract", "{sample}", "--bvh"],
    ],
)
def test_settings_are_checked_before_any_work(capsys, sample_bvh, argv):
    code, out, err = run(capsys, *[a.format(sample=sample_bvh) for a in argv])
    assert code == 2 and one_line_error(err) and out == ""


def test_info_takes_a_skeleton_with_its_motion_and_truncated_files_on_request(
    capsys, shared_data, sample_bvh, tmp_path
):
    asf, amc = shared_data / "asfamc" / "01.asf", shared_data / "asfamc" / "01_01.amc"
    code, out, _ = run(capsys, "info", asf, amc, "--json")
    assert code == 0 and json.loads(out)[0]["n_frames"] == 2751
    cut = tmp_path / "cut.bvh"
    cut.write_text("\n".join(sample_bvh.read_text().splitlines()[:-10]) + "\n")
    code, _, err = run(capsys, "info", cut)
    assert code == 1 and one_line_error(err)
    code, out, err = run(capsys, "info", cut, "--allow-truncated", "--json")
    assert code == 0 and json.loads(out)[0]["n_frames"] == 334
    assert err.strip().startswith("keyposes: warning:") and len(err.strip().splitlines()) == 1


def test_options_of_one_method_are_refused_for_another(capsys, sample_bvh):
    code, _, err = run(capsys, "extract", sample_bvh, "--method", "uniform", "--keys", "10", "--min-gap", "0.2")
    assert code == 2 and one_line_error(err) and "curves" in err
    code, _, err = run(capsys, "extract", sample_bvh, "--method", "saliency", "--keys", "10", "--features", "positions")
    assert code == 2 and one_line_error(err)


def test_features_reach_the_selectors_that_rebuild_them(capsys, sample_bvh):
    keys = {}
    for features in ("channels", "positions"):
        code, out, _ = run(
            capsys, "extract", sample_bvh, "--method", "greedy", "--keys", "12", "--features", features, "--json"
        )
        assert code == 0
        keys[features] = json.loads(out)["keys"]
    assert keys["channels"] != keys["positions"]


def test_length_unit_as_a_number(capsys, sample_bvh):
    code, out, _ = run(capsys, "info", sample_bvh, "--length-unit", "2.54", "--json")
    assert code == 0
    (rec,) = json.loads(out)
    assert rec["cm_per_unit"] == 2.54 and rec["length_unit"] == "in"


def test_info_says_how_the_length_unit_was_found(sample_bvh, capsys):
    assert main(["info", str(sample_bvh)]) == 0
    line = capsys.readouterr().out
    assert "unit cmu (5.644 cm, detected from a 26.2-unit rest pose: 148 cm tall, high confidence" in line
    assert main(["info", "--length-unit", "cm", str(sample_bvh)]) == 0
    assert "unit cm (1 cm, given)" in capsys.readouterr().out
