"""The exact cm optimum through the CLI and the public API (issue 9): the default measure of
--max-error, per-part budgets, the joints a record says counted, refusals in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

import keyposes as kp
from keyposes.cli import main
from keyposes.metrics import position_distances
from keyposes.reconstruction import rebuilt_positions


def _record(capsys, *argv):
    assert main([*map(str, argv), "--quiet", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_optimal_max_error_is_exact_in_cm_by_default(sample_bvh, capsys):
    rec = _record(capsys, "extract", sample_bvh, "--method", "optimal", "--max-error", "2")
    assert rec["params"]["budget"]["error_measure"] == "position_max_cm"
    assert rec["errors"]["position_max_cm"] <= 2.0
    uni = _record(capsys, "extract", sample_bvh, "--method", "uniform", "--max-error", "2")
    assert rec["n_keys"] <= uni["n_keys"]
    # exact: one key fewer anywhere cannot meet the budget; in particular no count below
    # gives optimal keys (of the position objective) that meet it
    motion = kp.read(sample_bvh)
    clip = kp.make_clip(motion)
    settings = kp.Settings(
        method="optimal", budget=kp.Budget(n_keys=rec["n_keys"] - 1), selector_options={"objective": "position_max"}
    )
    fewer = kp.extract(motion, settings, clip=clip)
    assert fewer.result.errors.position_max_cm > 2.0
    # the record's keys rebuild within the budget (library rebuild, clip rows)
    rows = np.asarray(rec["keys"]) - clip.start
    err = position_distances(clip.positions, rebuilt_positions(clip, rows, mode="slerp"))
    assert err.max() <= 2.0 + 1e-9
    assert set(rec["params"]["joint_budgets"]["joint_budgets_cm"].values()) == {2.0}


def test_per_part_budgets_and_left_out_joints_are_recorded(sample_bvh, capsys):
    rec = _record(
        capsys,
        "extract",
        sample_bvh,
        "--method",
        "optimal",
        "--max-error",
        "1",
        "--end-effectors",
        "3",
        "--exclude",
        "fingers",
    )
    jb = rec["params"]["joint_budgets"]
    assert "LThumb" in jb["joints_left_out"] and "LThumb" not in jb["joint_budgets_cm"]
    assert jb["joint_budgets_cm"]["LeftToeBase"] == 3.0 and jb["joint_budgets_cm"]["Spine"] == 1.0
    strict = _record(capsys, "extract", sample_bvh, "--method", "optimal", "--max-error", "1")
    assert rec["n_keys"] <= strict["n_keys"]


def test_a_position_objective_for_a_count(sample_bvh, capsys):
    pos = _record(capsys, "extract", sample_bvh, "--method", "optimal", "--keys", "20", "--objective", "position_max")
    chan = _record(capsys, "extract", sample_bvh, "--method", "optimal", "--keys", "20")
    assert pos["n_keys"] == chan["n_keys"] == 20
    assert pos["errors"]["position_max_cm"] <= chan["errors"]["position_max_cm"]
    assert "relative_weights" in pos["params"]["joint_budgets"]


@pytest.mark.parametrize(
    "argv,match",
    [
        (["--max-error", "1", "--exclude", "nose"], "unknown joint group 'nose'"),
        (["--keys", "10", "--exclude", "fingers"], "per-part budgets go with"),
        (["--keys", "10", "--objective", "median"], "invalid choice"),
    ],
)
def test_refusals_are_one_line_and_exit_2(sample_bvh, capsys, argv, match):
    assert main(["extract", str(sample_bvh), "--method", "optimal", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
