"""Forced keys from the command line: in every method's output, a count that cannot hold them
a one-line usage error, another record's keys, contact keys, a least spacing, whole frames."""

from __future__ import annotations

import json

import numpy as np
import pytest

from keyposes.cli import main

METHODS = ("uniform", "saliency", "quaternion", "greedy", "optimal")


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("method", METHODS)
def test_every_method_holds_the_forced_keys(capsys, sample_bvh, method):
    code, out, err = run(
        capsys, "extract", sample_bvh, "--method", method, "--keys", 12, "--force-keys", "100,101,250", "--json"
    )
    assert code == 0, err
    rec = json.loads(out)
    assert rec["n_keys"] == 12 and {100, 101, 250} <= set(rec["keys"])
    assert all(isinstance(k, int) for k in rec["keys"]) and rec["keys"] == sorted(set(rec["keys"]))
    assert rec["settings"]["constraints"] == {"force_keys": [100, 101, 250]}


def test_compare_and_the_paper_method_hold_them(capsys, sample_bvh):
    code, out, err = run(
        capsys,
        "compare",
        sample_bvh,
        "--methods",
        "curves,uniform,greedy,optimal",
        "--embeddings",
        "pca",
        "--force-keys",
        "60,61,300",
        "--json",
    )
    assert code == 0, err
    results = json.loads(out)["clips"][0]["results"]
    assert len(results) == 4
    for name, r in results.items():
        assert {60, 61, 300} <= set(r["keys"]), name


def test_a_count_that_cannot_hold_them_is_a_usage_error(capsys, sample_bvh):
    code, out, err = run(
        capsys, "extract", sample_bvh, "--method", "optimal", "--keys", 5, "--force-keys", "10,20,30,40,50,60"
    )
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "5 keys cannot hold the 8 forced keys" in err
    code, _, err = run(capsys, "extract", sample_bvh, "--keys", 5, "--force-keys", "10,x")
    assert code == 2 and "--force-keys takes file frame numbers" in err and err.count("\n") == 1
    code, _, err = run(capsys, "extract", sample_bvh, "--method", "uniform", "--keys", 9, "--force-keys", "999")
    assert code == 2 and "forced key 999 is outside the file frames used (1-343)" in err


def test_keys_from_another_record_and_contact_keys(capsys, sample_bvh, tmp_path):
    code, out, _ = run(capsys, "extract", sample_bvh, "--method", "uniform", "--keys", 6, "--json")
    first = json.loads(out)
    rec = tmp_path / "walk.keys.json"
    rec.write_text(out)
    code, out, err = run(
        capsys, "extract", sample_bvh, "--method", "optimal", "--keys", 14, "--force-keys-from", rec, "--json"
    )
    assert code == 0, err
    assert set(first["keys"]) <= set(json.loads(out)["keys"])
    bad = tmp_path / "bad.json"
    bad.write_text('{\n  "keys": [1,,\n}')
    code, _, err = run(capsys, "extract", sample_bvh, "--keys", 14, "--force-keys-from", bad)
    assert code == 1 and f"{bad}:2:" in err and err.count("\n") == 1
    code, out, _ = run(capsys, "contacts", sample_bvh, "--json")
    spans = json.loads(out)[0]["contacts"]
    events = {f for s in spans.values() for a, b in s for f in (a, b)}
    code, out, err = run(capsys, "extract", sample_bvh, "--method", "greedy", "--keys", 40, "--contact-keys", "--json")
    assert code == 0, err
    assert events <= set(json.loads(out)["keys"])


@pytest.mark.parametrize("method", METHODS)
def test_least_spacing(capsys, sample_bvh, method):
    code, out, err = run(
        capsys,
        "extract",
        sample_bvh,
        "--method",
        method,
        "--keys",
        20,
        "--min-spacing",
        12,
        "--force-keys",
        "150",
        "--json",
    )
    assert code == 0, err
    keys = json.loads(out)["keys"]
    assert len(keys) == 20 and 150 in keys and np.diff(keys).min() >= 12


def test_least_spacing_with_the_exact_cm_budget(capsys, sample_bvh):
    code, out, err = run(
        capsys, "extract", sample_bvh, "--method", "optimal", "--max-error", 3, "--min-spacing", 6, "--json"
    )
    assert code == 0, err
    rec = json.loads(out)
    assert np.diff(rec["keys"]).min() >= 6 and rec["errors"]["position_max_cm"] <= 3 + 1e-9
    code, _, err = run(capsys, "extract", sample_bvh, "--method", "optimal", "--max-error", 0.2, "--min-spacing", 40)
    assert code == 2 and "at least 40 frames apart" in err and err.count("\n") == 1


def test_foot_drift(capsys, sample_bvh):
    code, out, err = run(
        capsys, "extract", sample_bvh, "--method", "optimal", "--max-error", 2, "--foot-drift", 0.5, "--json"
    )
    assert code == 0, err
    e = json.loads(out)["errors"]
    assert e["stance_drift_max_cm"] <= 0.5 + 1e-9 and e["position_max_cm"] <= 2 + 1e-9
    code, _, err = run(capsys, "extract", sample_bvh, "--method", "optimal", "--keys", 20, "--foot-drift", 0.5)
    assert code == 2 and "go with an error budget in cm" in err


def test_key_times_are_whole_frames_in_the_export(capsys, sample_bvh, tmp_path):
    pygltflib = pytest.importorskip("pygltflib")
    out = tmp_path / "walk.glb"
    code, _, err = run(
        capsys,
        "export",
        sample_bvh,
        "-o",
        out,
        "--method",
        "optimal",
        "--max-error",
        2,
        "--foot-drift",
        0.5,
        "--contact-keys",
    )
    assert code == 0, err
    gltf = pygltflib.GLTF2().load(str(out))
    acc = gltf.accessors[gltf.animations[0].samplers[0].input]
    view = gltf.bufferViews[acc.bufferView]
    blob = gltf.binary_blob()
    times = np.frombuffer(blob[view.byteOffset + (acc.byteOffset or 0) :][: acc.count * 4], dtype="<f4")
    frames = times / 0.0083333  # the file's Frame Time
    np.testing.assert_allclose(frames, np.round(frames), atol=2e-3)
