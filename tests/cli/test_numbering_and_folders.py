"""What a new user meets first on the command line: key frames in the file's numbering, the
rebuilt clip frame for frame, folders, --frames, refusals that say what to do."""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import keyposes as kp
from keyposes.cli import main

REPO = Path(__file__).resolve().parents[2]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_extract_prints_the_key_frames_and_their_numbering(capsys, sample_bvh):
    code, out, _ = run(capsys, "extract", sample_bvh, "--method", "uniform", "--keys", "5", "--quiet")
    assert code == 0
    line = next(t for t in out.splitlines() if t.startswith("key frames"))
    assert "file numbering" in line and line.endswith(": 1 87 172 258 343")


def test_the_rebuilt_bvh_lines_up_with_the_original_frame_for_frame(capsys, sample_bvh, tmp_path):
    code, _, _ = run(
        capsys, "extract", sample_bvh, "--method", "uniform", "--keys", "5", "--out", tmp_path, "--bvh", "--quiet"
    )
    assert code == 0
    original, rebuilt = kp.read(sample_bvh), kp.read(tmp_path / "02_01_walk.rebuilt.bvh")
    rec = json.loads((tmp_path / "02_01_walk.keys.json").read_text())
    assert rebuilt.n_frames == original.n_frames == rec["n_frames"]
    assert np.array_equal(rebuilt.values[0], original.values[0])  # the T-pose, copied as it was
    for k in rec["keys"]:  # keys.json indexes both files
        assert np.array_equal(rebuilt.values[k], original.values[k])
    assert not np.array_equal(rebuilt.values[40], original.values[40])


def test_one_numbering_on_the_public_surface(sample_motion):
    ex = kp.extract(sample_motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=5)))
    assert list(ex.keys) == list(ex.result.keys) == ex.result.to_json()["keys"] == [1, 87, 172, 258, 343]
    assert list(ex.key_rows) == [0, 86, 171, 257, 342]
    c = kp.compare(sample_motion, methods=["uniform"], settings=kp.Settings(budget=kp.Budget(n_keys=5)))
    assert c.to_json()["results"]["uniform"]["keys"] == [1, 87, 172, 258, 343]


def test_a_budget_keeping_most_frames_warns_and_names_a_method_needing_fewer(capsys, sample_bvh):
    code, _, err = run(
        capsys,
        "extract",
        sample_bvh,
        "--method",
        "uniform",
        "--max-error",
        "0.2",
        "--error-measure",
        "position_max_cm",
        "--quiet",
    )
    assert code == 0
    (line,) = [t for t in err.splitlines() if "warning" in t]
    m = re.search(r"keeps (\d+) of 343 frames with uniform; --method (\w+) needs (\d+)", line)
    assert m and int(m[1]) > 343 / 2 and m[2] in ("greedy", "optimal") and int(m[3]) < int(m[1])


def test_without_matplotlib_plot_and_report_stop_before_any_work(capsys, sample_bvh, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    import keyposes.pipeline

    def no_work(*a, **k):
        raise AssertionError("ran before checking for matplotlib")

    monkeypatch.setattr(keyposes.pipeline, "extract", no_work)
    for argv in (
        ["plot", sample_bvh, "--kind", "poses", "-o", tmp_path / "p.png"],
        ["report", sample_bvh, "-o", tmp_path / "r.html"],
    ):
        code, out, err = run(capsys, *argv)
        assert code == 1 and err.count("\n") == 1 and "pip install 'keyposes[plot]'" in err
    assert not list(tmp_path.iterdir())
    from keyposes import report
    from keyposes.errors import MissingExtraError

    with pytest.raises(MissingExtraError):
        report.render_report(_tiny_extraction(), settings={}, versions={})


def _tiny_extraction():
    motion = kp.read(REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh")
    return kp.extract(motion, kp.Settings(method="uniform", budget=kp.Budget(n_keys=3)))


def test_a_folder_expands_to_its_clips_without_keyposes_outputs(capsys, sample_bvh, tmp_path):
    (tmp_path / "a" / "b").mkdir(parents=True)
    shutil.copy(sample_bvh, tmp_path / "a" / "b" / "walk.bvh")
    shutil.copy(sample_bvh, tmp_path / "a" / "walk.rebuilt.bvh")  # an earlier output
    (tmp_path / "a" / "notes.txt").write_text("not a clip")
    code, out, err = run(capsys, "info", tmp_path)
    assert code == 0, err
    assert out.count("\n") == 1 and "walk.bvh" in out and "rebuilt" not in out
    code, out, err = run(capsys, "extract", tmp_path, "--method", "uniform", "--keys", "4", "--quiet")
    assert code == 0 and "walk.bvh: 4 keys" in out
    (tmp_path / "empty").mkdir()
    code, _, err = run(capsys, "info", tmp_path / "empty")
    assert code == 2 and "no motion files" in err


def test_frames_narrow_every_command_in_file_numbering(capsys, sample_bvh, tmp_path):
    code, out, _ = run(
        capsys, "extract", sample_bvh, "--method", "uniform", "--keys", "3", "--frames", "100:200", "--json", "--quiet"
    )
    rec = json.loads(out)
    assert code == 0 and rec["keys"] == [100, 150, 200] and rec["frames_used"] == [100, 200]
    assert rec["settings"]["frames"] == [100, 200]
    code, out, _ = run(
        capsys,
        "compare",
        sample_bvh,
        "--methods",
        "uniform,optimal",
        "--keys",
        "3",
        "--frames",
        "100:200",
        "--json",
        "--quiet",
    )
    assert code == 0 and json.loads(out)["clips"][0]["frames_used"] == [100, 200]
    code, out, _ = run(capsys, "info", sample_bvh, "--frames", "10:19", "--json")
    assert code == 0 and json.loads(out)[0]["n_frames"] == 10
    code, _, _ = run(capsys, "convert", sample_bvh, "--frames", "0:9", "-o", tmp_path / "c.bvh")
    assert code == 0 and kp.read(tmp_path / "c.bvh").n_frames == 10
    code, _, _ = run(
        capsys,
        "plot",
        sample_bvh,
        "--kind",
        "poses",
        "--method",
        "uniform",
        "--keys",
        "3",
        "--frames",
        "100:200",
        "-o",
        tmp_path / "p.png",
        "--quiet",
    )
    assert code == 0 and (tmp_path / "p.png").exists()
    code, _, _ = run(
        capsys,
        "report",
        sample_bvh,
        "--methods",
        "uniform",
        "--keys",
        "3",
        "--frames",
        "100:200",
        "-o",
        tmp_path / "r.html",
        "--quiet",
    )
    assert code == 0 and "file frames 100-200" in (tmp_path / "r.html").read_text()
    for bad in ("5", "9:3", "0:400", "a:b"):
        code, _, err = run(capsys, "extract", sample_bvh, "--frames", bad, "--quiet")
        assert code == 2 and err.count("\n") == 1 and "--frames" in err


def test_a_clip_of_the_same_name_from_elsewhere_is_not_overwritten(capsys, sample_bvh, tmp_path):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        shutil.copy(sample_bvh, tmp_path / d / "11_01.bvh")
    out = tmp_path / "D"
    argv = ["--method", "uniform", "--keys", "4", "--out", out, "--quiet"]
    assert run(capsys, "extract", tmp_path / "a" / "11_01.bvh", *argv)[0] == 0
    assert run(capsys, "extract", tmp_path / "a" / "11_01.bvh", *argv)[0] == 0  # the same clip again: fine
    first = (out / "11_01.keys.json").read_text()
    code, _, err = run(capsys, "extract", tmp_path / "b" / "11_01.bvh", *argv)
    assert code == 1 and err.count("\n") == 1 and "not overwritten" in err and "a/11_01.bvh" in err
    assert (out / "11_01.keys.json").read_text() == first


def test_ordinals():
    from keyposes.report import ordinal

    assert [ordinal(n) for n in (1, 2, 3, 4, 11, 13, 23)] == ["1st", "2nd", "3rd", "4th", "11th", "13th", "23rd"]


def test_too_many_keys_says_the_reference_frame_was_left_out(capsys, sample_bvh):
    code, _, err = run(capsys, "extract", sample_bvh, "--keys", "344", "--quiet")
    assert code == 2 and err.count("\n") == 1
    assert "T-pose" in err and "--keep-reference-frame" in err and "344" in err
    assert (
        run(capsys, "extract", sample_bvh, "--keys", "344", "--keep-reference-frame", "--method", "uniform", "--quiet")[
            0
        ]
        == 0
    )


def test_markers_are_called_markers(tmp_path):
    from keyposes.outputs import point_word, summary_line

    assert point_word("c3d") == "markers" and point_word("bvh") == "joints"
    r = _tiny_extraction().result
    assert "markers" in summary_line(type(r)(**{**r.__dict__, "format": "c3d"}))


def test_amc_numbering_is_said(shared_data):
    from keyposes.outputs import info_line, keys_line

    m = kp.read(shared_data / "asfamc" / "01_01.amc")
    assert "frames numbered from 0 (the .amc labels its first frame 1)" in info_line(m.summary())
    r = kp.extract(m, kp.Settings(method="uniform", budget=kp.Budget(n_keys=3))).result
    assert "the .amc labels frame 0 as 1" in keys_line(r, m.meta) and keys_line(r, m.meta).endswith(
        f": 0 {r.keys[1]} {m.n_frames - 1}"
    )


def test_records_of_methods_that_do_not_embed_name_no_embedding():
    d = kp.Settings(method="optimal", budget=kp.Budget(n_keys=5)).to_dict()
    assert "embedding" not in d and "embedding_options" not in d and "random_state" not in d
    assert kp.Settings.from_dict(d) == kp.Settings(method="optimal", budget=kp.Budget(n_keys=5))
    assert kp.Settings().to_dict()["embedding"] == "tsne"
