"""Adding a selector is one entry in the registry: a toy one runs through the CLI's extract,
compare, batch and report without any other module knowing its name."""

from __future__ import annotations

import json

import numpy as np
import pytest

from keyposes.budget import check_n_keys
from keyposes.cli import main
from keyposes.selection import SELECTORS, Selector


def every_nth(x, n_keys, /, *, step=20):
    """Its own count: every ``step``-th frame; else the frames where the root moved most."""
    n = x.n_frames
    if n_keys is None:
        return np.unique(np.r_[np.arange(0, n, step), n - 1])
    n_keys = check_n_keys(n_keys, n)
    speed = np.linalg.norm(np.diff(x.positions[:, 0], axis=0), axis=1)
    inner = np.sort(np.argsort(-speed[1:-1], kind="stable")[: n_keys - 2] + 1)
    return np.r_[0, inner, n - 1]


TOY = Selector(every_nth, needs=("positions",), options=("step",), own_count=True)


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setitem(SELECTORS, "toy", TOY)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def test_extract(toy, capsys, sample_bvh):
    rec = json.loads(run(capsys, "extract", sample_bvh, "--method", "toy", "--json", "--quiet"))
    assert rec["method"] == "toy" and rec["embedding"] is None
    assert rec["keys"][:3] == [1, 21, 41] and rec["keys"][-1] == 343  # file numbering
    rec = json.loads(run(capsys, "extract", sample_bvh, "--method", "toy", "--keys", "9", "--json", "--quiet"))
    assert rec["n_keys"] == 9 and rec["errors"]["position_max_cm"] > 0


def test_compare_takes_its_own_count_from_it(toy, capsys, sample_bvh):
    out = run(capsys, "compare", sample_bvh, "--methods", "toy,uniform,optimal", "--json", "--quiet")
    (clip,) = json.loads(out)["clips"]
    assert list(clip["results"]) == ["toy", "uniform", "optimal"]
    assert {r["n_keys"] for r in clip["results"].values()} == {len(range(0, 343, 20)) + 1}


def test_batch(toy, capsys, sample_bvh, tmp_path):
    out = run(capsys, "batch", sample_bvh, "--method", "toy", "--rate", "0.05", "--out", tmp_path, "--json", "--quiet")
    summary = json.loads(out)
    assert summary["n_failed"] == 0 and summary["n_keys"] == 17
    assert json.loads((tmp_path / "02_01_walk.keys.json").read_text())["method"] == "toy"


def test_report(toy, capsys, sample_bvh, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r.html"
    run(capsys, "report", sample_bvh, "--methods", "toy,uniform", "--keys", "12", "-o", out, "--quiet")
    assert ">toy<" in out.read_text()


def test_an_option_it_does_not_declare_is_refused(toy, capsys, sample_bvh):
    assert main(["extract", str(sample_bvh), "--method", "toy", "--min-gap", "0.2"]) == 2
    assert "takes no option min_gap" in capsys.readouterr().err
