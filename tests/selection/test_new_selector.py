"""Adding a selector or an embedding, each with an option, is one new file and one registry line.

The two files below are written as they would be added to the package (``selection/toy.py``,
``embedding/_toy.py``), imported, and entered in the registries (``SELECTORS["toy"] = ...``,
``EMBEDDINGS["toy"] = ...``: the registry line). Nothing else changes, yet both, and their
options, reach ``keyposes extract --help``, extract, compare, batch (in worker processes) and
the report, and a value outside an option's declared range is refused in one line.
"""

from __future__ import annotations

import importlib
import json

import pytest

from keyposes.cli import main
from keyposes.embedding import EMBEDDINGS
from keyposes.selection import SELECTORS

#: The new selector's file: its function, its options table, its registry entry.
TOY_SELECTOR = '''
import numpy as np

from keyposes.budget import check_n_keys
from keyposes.options import Option
from keyposes.selection._protocol import Selector


def every_nth(x, n_keys, /, *, step=20):
    """Its own count: every ``step``-th frame; else the frames where the root moved most."""
    n = x.n_frames
    if n_keys is None:
        return np.unique(np.r_[np.arange(0, n, step), n - 1])
    n_keys = check_n_keys(n_keys, n)
    speed = np.linalg.norm(np.diff(x.positions[:, 0], axis=0), axis=1)
    inner = np.sort(np.argsort(-speed[1:-1], kind="stable")[: n_keys - 2] + 1)
    return np.r_[0, inner, n - 1]


OPTIONS = (Option("step", "int", 20, "frames between the keys of its own count", unit="frames", low=1,
                  flag="--toy-step", metavar="FRAMES"),)
SELECTOR = Selector(every_nth, needs=("positions",), options=OPTIONS, own_count=True, summary="a toy")
'''

#: The new embedding's file: its run, its options table, its registry entry.
TOY_EMBEDDING = '''
import numpy as np

from keyposes.embedding._protocol import Embedding
from keyposes.options import Option


def run(X, n_components, random_state, progress, *, scale):
    """The first ``n_components`` feature columns, times ``scale``."""
    return np.asarray(X[:, :n_components], dtype=np.float64) * scale


OPTIONS = (Option("scale", "float", 1.0, "multiplies every coordinate", low=0, closed="neither",
                  flag="--toy-scale"),
           Option("standardize", "bool", False, "scale every feature column to unit variance first"))
EMBEDDING = Embedding(run, OPTIONS, "toy embedding", summary="the first feature columns")
'''


@pytest.fixture
def toy(monkeypatch, tmp_path):
    """The two new files, and one registry line each."""
    (tmp_path / "toy_selector.py").write_text(TOY_SELECTOR)
    (tmp_path / "toy_embedding.py").write_text(TOY_EMBEDDING)
    monkeypatch.syspath_prepend(str(tmp_path))  # batch workers are spawned with this path too
    selector, embedding = importlib.import_module("toy_selector"), importlib.import_module("toy_embedding")
    monkeypatch.setitem(SELECTORS, "toy", selector.SELECTOR)
    monkeypatch.setitem(EMBEDDINGS, "toy", embedding.EMBEDDING)
    yield sorted(p.name for p in tmp_path.iterdir())


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def test_the_files_added_are_the_two_new_modules(toy):
    assert toy == ["toy_embedding.py", "toy_selector.py"]


def test_extract_help_lists_both_and_their_options(toy, capsys):
    out = run_help(capsys, "extract")
    assert "toy method (a toy)" in out and "--toy-step FRAMES" in out and "(default: 20 frames)" in out
    assert "toy embedding settings (the first feature columns)" in out and "--toy-scale" in out
    assert "{curves,uniform,saliency,quaternion,greedy,optimal,toy}" in out


def run_help(capsys, command):
    assert main([command, "--help"]) == 0
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines


def test_extract_with_the_option(toy, capsys, sample_bvh):
    rec = json.loads(run(capsys, "extract", sample_bvh, "--method", "toy", "--json", "--quiet"))
    assert rec["method"] == "toy" and rec["embedding"] is None
    assert rec["keys"][:3] == [1, 21, 41] and rec["keys"][-1] == 343  # file numbering
    rec = json.loads(run(capsys, "extract", sample_bvh, "--method", "toy", "--toy-step", "50", "--json", "--quiet"))
    assert rec["keys"][:3] == [1, 51, 101] and rec["settings"]["selector_options"] == {"step": 50}
    rec = json.loads(run(capsys, "extract", sample_bvh, "--method", "toy", "--keys", "9", "--json", "--quiet"))
    assert rec["n_keys"] == 9 and rec["errors"]["position_max_cm"] > 0


def test_extract_with_the_embedding_and_its_option(toy, capsys, sample_bvh):
    one = json.loads(run(capsys, "extract", sample_bvh, "--embedding", "toy", "--keys", "12", "--json", "--quiet"))
    two = json.loads(
        run(
            capsys, "extract", sample_bvh, "--embedding", "toy", "--toy-scale", "2", "--keys", "12", "--json", "--quiet"
        )
    )
    assert one["method"] == "curves" and one["embedding"] == "toy" and one["n_keys"] == 12
    assert two["params"]["embedding"] == {"method": "toy", "n_components": 3, "scale": 2.0, "standardize": False}
    assert two["keys"] == one["keys"]  # the curves' extrema do not move when the coordinates are scaled


def test_values_outside_the_declared_range_are_refused(toy, capsys, sample_bvh):
    assert main(["extract", str(sample_bvh), "--method", "toy", "--toy-step", "0"]) == 2
    assert "step must be at least 1, got 0" in capsys.readouterr().err
    assert main(["extract", str(sample_bvh), "--embedding", "toy", "--toy-scale", "-1"]) == 2
    assert "scale must be positive, got -1.0" in capsys.readouterr().err


def test_compare_takes_its_own_count_from_it(toy, capsys, sample_bvh):
    out = run(
        capsys,
        "compare",
        sample_bvh,
        "--methods",
        "toy,uniform,optimal,curves",
        "--embeddings",
        "toy",
        "--json",
        "--quiet",
    )
    (clip,) = json.loads(out)["clips"]
    assert set(clip["results"]) == {"toy", "curves:toy", "uniform", "optimal"}
    assert {r["n_keys"] for r in clip["results"].values()} == {len(range(0, 343, 20)) + 1}


def test_batch(toy, capsys, sample_bvh, tmp_path):
    out = run(
        capsys,
        "batch",
        sample_bvh,
        "--method",
        "toy",
        "--toy-step",
        "40",
        "--rate",
        "0.05",
        "--out",
        tmp_path / "a",
        "--json",
        "--quiet",
    )
    summary = json.loads(out)
    assert summary["n_failed"] == 0 and summary["n_keys"] == 17
    rec = json.loads((tmp_path / "a" / "02_01_walk.keys.json").read_text())
    assert rec["method"] == "toy" and rec["settings"]["selector_options"] == {"step": 40}
    out = run(
        capsys,
        "batch",
        sample_bvh,
        "--embedding",
        "toy",
        "--toy-scale",
        "3",
        "--keys",
        "10",
        "--out",
        tmp_path / "b",
        "--json",
        "--quiet",
    )
    assert json.loads(out)["n_failed"] == 0
    rec = json.loads((tmp_path / "b" / "02_01_walk.keys.json").read_text())
    assert rec["embedding"] == "toy" and rec["params"]["embedding"]["scale"] == 3.0


def test_report(toy, capsys, sample_bvh, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r.html"
    run(
        capsys,
        "report",
        sample_bvh,
        "--methods",
        "toy,uniform,curves",
        "--embeddings",
        "toy",
        "--keys",
        "12",
        "-o",
        out,
        "--quiet",
    )
    text = out.read_text()
    assert ">toy<" in text and "curves:toy" in text


def test_an_option_it_does_not_declare_is_refused(toy, capsys, sample_bvh):
    assert main(["extract", str(sample_bvh), "--method", "toy", "--min-gap", "0.2"]) == 2
    assert "takes no option min_gap" in capsys.readouterr().err
