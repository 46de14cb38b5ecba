"""Settings and Result: validated once, frozen, picklable, and the record reads back."""

from __future__ import annotations

import dataclasses
import json
import pickle

import pytest

from keyposes import Budget, Result, Settings, SettingsError, extract
from keyposes.result import BATCH_COLUMNS, COMPARE_COLUMNS, TABLE_COLUMNS


def test_settings_are_frozen_picklable_and_read_back(tmp_path):
    s = Settings(
        method="curves",
        embedding="pca",
        features="positions",
        budget=Budget(key_rate=0.04),
        selector_options={"kinds": ["extrema"], "min_gap": 0.2},
        embedding_options={"standardize": True},
    )
    assert pickle.loads(pickle.dumps(s)) == s
    assert Settings.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert s.selector_options["kinds"] == ("extrema",)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.method = "uniform"  # type: ignore[misc]
    toml = tmp_path / "run.toml"
    toml.write_text('method = "optimal"\nfeatures = "positions"\n[budget]\nmax_error = 2.5\nmeasure = "max_abs"\n')
    t = Settings.from_toml(toml)
    assert (t.method, t.features, t.budget) == ("optimal", "positions", Budget(max_error=2.5, measure="max_abs"))
    toml.write_text('method = "optimal"\n[budget]\nn_keys = 1\n')
    with pytest.raises(SettingsError, match="run.toml: n_keys must be at least 2"):
        Settings.from_toml(toml)
    toml.write_text('methods = "optimal"\n')
    with pytest.raises(SettingsError, match="unknown setting"):
        Settings.from_toml(toml)


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"rebuild": "cubic"}, "rebuild"),
        ({"method": "uniform", "features": "positions"}, "does not use"),
        ({"method": "uniform", "selector_options": {"min_gap": 0.1}}, "belongs to curves"),
        ({"embedding_options": {"perplexity": -1}}, "perplexity"),
        ({"embedding": "pca", "embedding_options": {"perplexity": 5}}, "unknown option"),
        ({"random_state": 1.5}, "random_state"),
        ({"selector_options": {"min_gap": -1}}, "min_gap"),
    ],
)
def test_settings_refuse_what_cannot_work(bad, match):
    with pytest.raises(SettingsError, match=match):
        Settings(**bad)


@pytest.mark.parametrize(
    "bad",
    [
        dict(n_keys=2, max_error=1.0),
        dict(key_rate=0.0),
        dict(max_error=-1.0),
        dict(max_error=float("nan")),
        dict(n_keys=2.5),
        dict(measure="rmse"),
    ],
)
def test_budget_refuses_what_cannot_work(bad):
    with pytest.raises(SettingsError):
        Budget(**bad)


def test_result_round_trips_and_has_one_row(sample_motion):
    s = Settings(method="curves", embedding="pca", budget=Budget(key_rate=0.05))
    r = extract(sample_motion, s).result
    assert Result.from_json(json.loads(json.dumps(r.to_json()))) == r
    row = r.row()
    assert set(TABLE_COLUMNS) | set(COMPARE_COLUMNS) | set(BATCH_COLUMNS) <= set(row)
    assert row["method"] == "curves:pca" and row["keys"][0] == r.frames_used[0]
    assert r.errors.position_max_frame >= r.frames_used[0], "worst frame in file numbering"
    assert r.to_json()["params"]["budget"] == {
        "n_keys": r.n_keys,
        "key_rate": 0.05,
        "max_error": None,
        "error_measure": "position_max_cm",
    }
