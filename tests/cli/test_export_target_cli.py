"""``export --target blender|spec`` and ``--interpolation cubic`` through the CLI: the rebuild the
target plays is the one measured and budgeted, cubic budgets give the fewest cubic keys, and
every record and export says how many floats it stores."""

from __future__ import annotations

import json

import numpy as np

import keyposes as kp
from keyposes.cli import main
from keyposes.metrics import position_distances
from keyposes.reconstruction import rebuilt_positions
from keyposes.selection.optimal.cubic import cubic_positions, fewest_cubic_keys


def _record(capsys, *argv):
    assert main([*map(str, argv), "--quiet", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_target_blender_budgets_the_nlerp_rebuild(sample_bvh, tmp_path, capsys):
    out = tmp_path / "walk.glb"
    rec = _record(
        capsys, "export", sample_bvh, "-o", out, "--target", "blender", "--method", "optimal", "--max-error", "2"
    )
    assert rec["settings"]["rebuild"] == "nlerp" and rec["params"]["rebuild"] == "nlerp"
    ex = rec["export"]
    assert ex["target"] == "blender" and ex["played_rebuild"] == "nlerp"
    assert ex["played_position_max_cm"] <= 2.0 + 1e-9
    clip = kp.make_clip(kp.read(sample_bvh))
    rows = np.asarray(rec["keys"]) - clip.start
    err = position_distances(clip.positions, rebuilt_positions(clip, rows, mode="nlerp"))
    assert err.max() <= 2.0 + 1e-9
    assert abs(ex["played_position_max_cm"] - err.max()) < 1e-6
    assert rec["stored_floats"] == rec["n_keys"] * (1 + rec["values_per_key"]) and rec["values_per_key"] == 96
    # --rebuild given: it wins over the target's default
    rec = _record(
        capsys,
        "export",
        sample_bvh,
        "-o",
        tmp_path / "b.glb",
        "--target",
        "blender",
        "--rebuild",
        "slerp",
        "--method",
        "uniform",
        "--keys",
        "12",
    )
    assert rec["settings"]["rebuild"] == "slerp" and rec["export"]["played_rebuild"] == "nlerp"
    # the default target is the glTF specification (slerp)
    rec = _record(capsys, "export", sample_bvh, "-o", tmp_path / "c.glb", "--method", "uniform", "--keys", "12")
    assert rec["settings"]["rebuild"] == "slerp" and rec["export"]["target"] == "spec"


def test_cubic_for_blender_says_so_in_one_line(sample_bvh, tmp_path, capsys):
    assert (
        main(
            [
                "export",
                str(sample_bvh),
                "-o",
                str(tmp_path / "c.glb"),
                "--target",
                "blender",
                "--interpolation",
                "cubic",
                "--method",
                "uniform",
                "--keys",
                "10",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err.strip().splitlines()
    warned = [line for line in err if "warning" in line]
    assert len(warned) == 1 and "drops the tangents" in warned[0] and "c.glb" in warned[0]


def test_extract_cubic_max_error_gives_the_fewest_cubic_keys(sample_bvh, tmp_path, capsys):
    rec = _record(capsys, "extract", sample_bvh, "--method", "optimal", "--max-error", "2", "--interpolation", "cubic")
    clip = kp.make_clip(kp.read(sample_bvh))
    best = fewest_cubic_keys(clip, 2.0)
    assert rec["n_keys"] == best.n_keys and best.exact
    assert rec["settings"]["interpolation"] == "cubic"
    assert rec["stored_floats"] == rec["n_keys"] * (1 + 3 * rec["values_per_key"])
    rows = np.asarray(rec["keys"]) - clip.start
    assert position_distances(clip.positions, cubic_positions(clip, rows)).max() <= 2.0 + 1e-9
    assert rec["errors"]["position_max_cm"] <= 2.0 + 1e-9
    # export plays the same keys as the record measured
    ex = _record(
        capsys,
        "export",
        sample_bvh,
        "-o",
        tmp_path / "c.glb",
        "--method",
        "optimal",
        "--max-error",
        "2",
        "--interpolation",
        "cubic",
    )
    assert ex["keys"] == rec["keys"]
    assert abs(ex["export"]["played_position_max_cm"] - rec["errors"]["position_max_cm"]) < 1e-5
