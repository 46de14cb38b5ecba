"""Batch summaries carry the feet: the skate fields are columns of summary.csv, equal to each
clip's record, and forced contact keys reach every clip's keys."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

import keyposes as kp
from keyposes.batch import run_batch
from keyposes.key_constraints import KeyConstraints


def test_summary_csv_has_the_skate_of_every_clip(sample_bvh, tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(sample_bvh, src / "walk.bvh")
    settings = kp.Settings(method="uniform", budget=kp.Budget(n_keys=30), constraints=KeyConstraints(contact_keys=True))
    run = run_batch([src], settings, tmp_path / "out", jobs=1, timeout=120)
    assert run.summary["n_done"] == 1
    (row,) = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    rec = json.loads((tmp_path / "out" / "walk.keys.json").read_text())
    for k in ("skate_cm", "stance_drift_max_cm", "skating_ratio", "skating_ratio_original"):
        assert float(row[k]) == pytest.approx(rec["errors"][k])
    from keyposes.contacts import clip_contacts

    spans = clip_contacts(kp.make_clip(kp.read(sample_bvh))).spans()
    events = {a + 1 for s in spans.values() for span in s for a in span}  # T-pose frame 0 left out
    assert events <= set(rec["keys"])
