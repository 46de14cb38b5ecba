"""t-SNE on long takes from the command line: ``--tsne-stride K`` / ``--tsne-max-frames N``.

The option belongs to the embedding stage (``Settings.embedding_options``: ``stride``,
``max_frames``), is checked with the other t-SNE options, recorded in the JSON and reaches
extract, compare and batch. Stride 1 is the full run; stride K embeds every K-th frame and
the last (``keyposes.embedding.subsample``), whose effect on the keys docs/method.md section 9 measures.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import keyposes as kp
from keyposes import embedding
from keyposes.cli import main
from keyposes.embedding import _tsne
from keyposes.embedding.subsample import subsample_rows


def _counting(monkeypatch):
    """Record how many frames every t-SNE run is given."""
    seen: list[int] = []
    real = _tsne.TSNE

    def tsne(X, *args, **kw):
        seen.append(X.shape[0])
        return real.run(X, *args, **kw)

    counting = dataclasses.replace(real, run=tsne)
    monkeypatch.setattr(_tsne, "TSNE", counting)
    monkeypatch.setitem(embedding.EMBEDDINGS, "tsne", counting)
    return seen


def _n_used(rec):
    first, last = rec["frames_used"]  # file frames, inclusive
    return last - first + 1


def _extract_json(capsys, *args):
    assert main(["extract", *map(str, args), "--json", "--quiet"]) == 0
    return json.loads(capsys.readouterr().out)


def test_stride_1_is_the_full_embedding_to_the_bit():
    X = np.random.default_rng(3).normal(size=(120, 9))
    full = embedding.embed(X, "tsne", max_iter=250)
    np.testing.assert_array_equal(embedding.embed(X, "tsne", max_iter=250, stride=1), full)
    assert embedding.embedding_params("tsne")["stride"] == 1  # recorded, and the default


@pytest.mark.slow
def test_stride_4_embeds_every_4th_frame_and_keeps_the_keys(sample_bvh, capsys, monkeypatch):
    full = _extract_json(capsys, sample_bvh)
    seen = _counting(monkeypatch)
    sub = _extract_json(capsys, sample_bvh, "--tsne-stride", "4")
    n = _n_used(full)
    assert seen == [len(subsample_rows(n, 4))] and seen[0] >= math.ceil(n / 4)
    assert sub["params"]["embedding"]["stride"] == 4
    assert full["params"]["embedding"]["stride"] == 1
    # docs/method.md section 9 on this clip (CMU 02_01): 14 -> 15 keys, every full-run key with a
    # key of the stride-4 run within 12 frames (0.1 s); the test allows a key or two more and 90 %.
    a, b = np.asarray(full["keys"]), np.asarray(sub["keys"])
    assert abs(len(a) - len(b)) <= 2
    near = np.abs(a[:, None] - b[None, :]).min(axis=1) <= 12
    assert near.mean() >= 0.9
    assert sub["errors"]["mae"] <= 1.25 * full["errors"]["mae"]


def test_max_frames_chooses_the_stride(sample_bvh, capsys, monkeypatch):
    seen = _counting(monkeypatch)
    rec = _extract_json(
        capsys, sample_bvh, "--tsne-max-frames", "100", "--max-iter", "250", "--early-exaggeration-iter", "50"
    )
    n = _n_used(rec)
    assert seen == [len(subsample_rows(n, embedding.tsne_stride(n, max_frames=100)))]
    assert seen[0] <= 100 and embedding.tsne_stride(n, max_frames=100) == math.ceil((n - 1) / 99)
    assert rec["params"]["embedding"]["max_frames"] == 100


@pytest.mark.parametrize("emb", ["pca", "isomap"])
def test_refused_for_pca_and_isomap_in_one_line(sample_bvh, capsys, emb):
    assert main(["extract", str(sample_bvh), "--embedding", emb, "--tsne-stride", "4"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "t-SNE option" in err and "Traceback" not in err
    with pytest.raises(kp.SettingsError, match="t-SNE option"):
        kp.Settings(embedding=emb, embedding_options={"max_frames": 1000})


@pytest.mark.parametrize(
    "bad, says",
    [
        (["--tsne-stride", "0"], "at least 1"),
        (["--tsne-max-frames", "3"], "at least 5"),
        (["--tsne-stride", "2", "--tsne-max-frames", "100"], "not both"),
    ],
)
def test_bad_values_are_refused_before_any_work(sample_bvh, capsys, bad, says, tmp_path):
    assert main(["extract", str(sample_bvh), "--out", str(tmp_path / "out"), *bad]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_compare_and_batch_take_it_and_record_it(sample_bvh, capsys, tmp_path, monkeypatch):
    seen = _counting(monkeypatch)
    args = ["--tsne-stride", "4", "--max-iter", "250", "--early-exaggeration-iter", "50", "--quiet"]
    assert main(["compare", str(sample_bvh), "--methods", "curves,uniform", "--json", *args]) == 0
    clip = json.loads(capsys.readouterr().out)["clips"][0]
    # compare's JSON holds no settings: the frames t-SNE was given show the stride
    assert seen == [len(subsample_rows(_n_used(clip), 4))]  # 87 of 343 frames
    monkeypatch.undo()  # the counting t-SNE is a local function: it cannot travel to a batch worker
    assert main(["batch", str(sample_bvh), "--out", str(tmp_path / "run"), *args]) == 0
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["settings"]["embedding_options"]["stride"] == 4
