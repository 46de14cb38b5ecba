"""``keyposes contacts``, and the skate fields in ``compare --json`` and ``--csv``."""

from __future__ import annotations

import csv
import io
import json

from keyposes.cli import main
from keyposes.contacts import clip_contacts
from keyposes.features import make_clip
from keyposes.io import read


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def test_contacts_json_in_file_numbering(capsys, sample_bvh):
    code, out, err = run(capsys, "contacts", sample_bvh, "--json")
    assert code == 0, err
    (rec,) = json.loads(out)
    assert set(rec) == {"source", "floor_cm", "contacts", "apexes", "holds"}
    assert rec["source"] == str(sample_bvh)
    assert set(rec["contacts"]) == {"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"}
    clip = make_clip(read(sample_bvh))  # the T-pose frame 0 left out: row 0 is file frame 1
    found = clip_contacts(clip)
    for name, spans in found.spans().items():
        assert rec["contacts"][name] == [[a + 1, b + 1] for a, b in spans]
    for spans in rec["contacts"].values():
        assert spans and all(1 <= a <= b <= 343 for a, b in spans)
    # --frames keeps the file's numbering
    code, out, _ = run(capsys, "contacts", sample_bvh, "--json", "--frames", "100:200")
    (cut,) = json.loads(out)
    assert all(100 <= a <= b <= 200 for s in cut["contacts"].values() for a, b in s)


def test_contacts_text_and_thresholds(capsys, sample_bvh):
    code, out, _ = run(capsys, "contacts", sample_bvh)
    assert code == 0 and "LeftToeBase: 3 contact spans" in out and "floor at" in out
    # a floor 50 cm down puts every foot in the air
    code, out, _ = run(capsys, "contacts", sample_bvh, "--json", "--floor-height", "-50")
    (rec,) = json.loads(out)
    assert rec["floor_cm"] == -50 and all(s == [] for s in rec["contacts"].values())


def test_contacts_bad_options_are_one_line_usage_errors(capsys, sample_bvh):
    for flag, value in (("--contact-height", "0"), ("--contact-speed", "-1"), ("--min-contact", "0")):
        code, out, err = run(capsys, "contacts", sample_bvh, flag, value)
        assert code == 2 and out == "" and err.count("\n") == 1 and flag in err


def test_contacts_of_a_clip_without_feet(capsys, tmp_path):
    from builders import TINY_BVH

    f = tmp_path / "spine.bvh"
    f.write_text(TINY_BVH)
    code, out, err = run(capsys, "contacts", f, "--json", "--keep-reference-frame")
    assert code == 0
    (rec,) = json.loads(out)
    assert rec["contacts"] == {} and rec["floor_cm"] is None and "no foot joint" in rec["note"]
    assert "no foot joint" in err and err.count("\n") == 1
    code, out, _ = run(capsys, "extract", f, "--method", "uniform", "--keys", "2", "--keep-reference-frame", "--json")
    errors = json.loads(out)["errors"]
    assert code == 0 and all(
        errors[k] is None for k in ("skate_cm", "stance_drift_max_cm", "skating_ratio", "skating_ratio_original")
    )


def test_compare_json_and_csv_have_the_skate(capsys, sample_bvh, tmp_path):
    code, out, err = run(capsys, "compare", sample_bvh, "--methods", "uniform,greedy", "--keys", "15", "--json")
    assert code == 0, err
    rec = json.loads(out)
    results = rec["clips"][0]["results"] if "clips" in rec else rec["results"]
    for r in results.values():
        assert r["skate_cm"] > 0 and r["stance_drift_max_cm"] > 0
        assert 0 <= r["skating_ratio"] <= 1 and 0 <= r["skating_ratio_original"] <= 1
    code, out, _ = run(capsys, "compare", sample_bvh, "--methods", "uniform,greedy", "--keys", "15", "--csv")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert len(rows) == 2
    assert float(rows[0]["skate_cm"]) > 0 and rows[0]["skating_ratio_original"] == rows[1]["skating_ratio_original"]
