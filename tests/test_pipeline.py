"""The whole job on real clips: invariants of extract and compare."""

import numpy as np
import pytest

from keyposes import Budget, Settings, SettingsError, compare, extract
from keyposes.evaluation import evaluate
from keyposes.reconstruction import interpolate
from keyposes.selection.optimal.channels import optimal_path

from builders import reference_rebuild


def check_keys(result, n_frames_used):
    keys = np.array(result.keys)
    first, last = result.frames_used
    assert last - first + 1 == n_frames_used
    assert np.all(np.diff(keys) > 0), "keys sorted and unique"
    assert keys[0] == first and keys[-1] == last, "ends included"
    assert result.n_keys == len(keys)
    assert result.compression_ratio == pytest.approx(len(keys) / n_frames_used)


def uniform(n_keys, **kw):
    return Settings(method="uniform", budget=Budget(n_keys=n_keys), **kw)


def test_reference_frame_left_out_by_default_and_kept_on_request(sample_motion):
    ex = extract(sample_motion, uniform(10))
    assert sample_motion.reference_frame == 0
    assert ex.result.frames_used == (1, sample_motion.n_frames - 1)
    ex2 = extract(sample_motion, uniform(10, keep_reference_frame=True))
    assert ex2.result.frames_used == (0, sample_motion.n_frames - 1)
    assert ex.keys[0] == 1 and ex.key_rows[0] == 0, "keys in file numbering, rows from the first frame used"


@pytest.mark.parametrize("embedding", ["tsne", "pca", "isomap"])
def test_curves_extract_is_deterministic_and_well_formed(sample_motion, sample_clip, embedding):
    s = Settings(embedding=embedding, random_state=3)
    a = extract(sample_motion, s, clip=sample_clip)
    b = extract(sample_motion, s, clip=sample_clip)
    assert a.result.keys == b.result.keys
    check_keys(a.result, sample_clip.n_frames)
    assert a.Y.shape == (sample_clip.n_frames, 3)
    assert a.result.embedding == embedding and a.result.method == "curves"
    assert a.result.to_json()["params"]["embedding"], "every setting that shaped the result is recorded"


def test_all_frames_as_keys_rebuild_exactly(sample_clip):
    keys = np.arange(sample_clip.n_frames)
    for rebuild in ("slerp", "linear"):
        ev = evaluate(sample_clip, keys, rebuild=rebuild)
        assert ev.errors["mae"] == 0 and ev.errors["max_abs"] == 0
        assert ev.errors["position_max_cm"] < 1e-9


def test_mae_matches_an_independent_computation(sample_motion, sample_clip):
    ex = extract(sample_motion, uniform(12), clip=sample_clip)
    X = sample_clip.channels
    Xr = reference_rebuild(X, ex.key_rows)
    d = Xr - X
    rot = sample_clip.rotation_columns
    d[:, rot] = (d[:, rot] + 180) % 360 - 180
    assert ex.result.errors.mae == pytest.approx(np.abs(d).mean(), rel=1e-10)
    np.testing.assert_allclose(interpolate(X, ex.key_rows), Xr, atol=1e-9)


def test_key_rate_and_count_budgets(sample_motion, sample_clip):
    n = sample_clip.n_frames
    assert Budget(key_rate=0.05).count(n) == round(0.05 * n)
    ex = extract(sample_motion, Settings(method="greedy", budget=Budget(key_rate=0.05)), clip=sample_clip)
    assert ex.result.n_keys == round(0.05 * n)
    for bad in (1, 0):
        with pytest.raises(SettingsError):
            Budget(n_keys=bad)
    with pytest.raises(SettingsError, match=str(sample_motion.source)):
        extract(sample_motion, uniform(n + 1), clip=sample_clip)
    with pytest.raises(SettingsError):
        Budget(n_keys=5, key_rate=0.1)


def test_error_budget_in_centimetres_is_met_with_fewer_keys_when_looser(sample_motion, sample_clip):
    tight = extract(sample_motion, Settings(method="greedy", budget=Budget(max_error=2.0)), clip=sample_clip)
    loose = extract(sample_motion, Settings(method="greedy", budget=Budget(max_error=8.0)), clip=sample_clip)
    assert tight.result.errors.position_max_cm <= 2.0
    assert loose.result.errors.position_max_cm <= 8.0
    assert loose.result.n_keys < tight.result.n_keys


def test_compare_uses_one_count_and_optimal_bounds_squared_error(sample_motion):
    c = compare(sample_motion, methods=["curves", "uniform", "greedy", "optimal"], embeddings=["pca"])
    counts = {name: ex.result.n_keys for name, ex in c.results.items()}
    assert set(counts) == {"curves:pca", "uniform", "greedy", "optimal"}
    assert len(set(counts.values())) == 1, counts
    rmse = {name: ex.result.errors.rmse for name, ex in c.results.items()}
    assert all(rmse["optimal"] <= v + 1e-9 for v in rmse.values()), rmse
    record = c.to_json()
    assert record["n_keys"] == counts["optimal"] and set(record["results"]) == set(counts)


def test_unknown_names_are_settings_errors():
    with pytest.raises(SettingsError, match="embedding"):
        Settings(embedding="umap")
    with pytest.raises(SettingsError, match="method"):
        Settings(method="magic")
    with pytest.raises(SettingsError, match="features"):
        Settings(features="pixels")


def test_optimal_meets_a_channel_budget_with_the_fewest_keys(sample_motion, sample_clip):
    def run(method):
        budget = Budget(max_error=10.0, measure="max_abs")  # degrees / file units, any channel
        return extract(sample_motion, Settings(method=method, budget=budget), clip=sample_clip).result

    opt = run("optimal")
    assert opt.errors.max_abs <= 10.0
    for method in ("uniform", "greedy"):
        other = run(method)
        assert other.errors.max_abs <= 10.0
        assert opt.n_keys <= other.n_keys, method
    # one key fewer cannot meet the budget, whichever keys are taken
    path = optimal_path(sample_clip.channels, max_keys=opt.n_keys - 1, objective="max", norm="linf")
    assert path.errors[opt.n_keys - 1] > 10.0


def test_embeddings_are_computed_once_per_settings(sample_motion, sample_clip):
    from keyposes.pipeline import Embeddings

    cache = Embeddings(sample_clip)
    s = Settings(embedding="pca")
    a = extract(sample_motion, s, clip=sample_clip, embeddings=cache)
    b = extract(sample_motion, s.replace(budget=Budget(n_keys=9)), clip=sample_clip, embeddings=cache)
    assert a.Y is b.Y
    c = extract(sample_motion, s.replace(features="positions"), clip=sample_clip, embeddings=cache)
    assert c.Y is not a.Y
