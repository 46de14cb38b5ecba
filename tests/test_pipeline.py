"""The whole job on real clips: invariants of extract and compare."""

import numpy as np
import pytest

from keyposes.features import make_clip
from keyposes.io import read
from keyposes.pipeline import compare, evaluate, extract, resolve_count
from keyposes.reconstruction import interpolate


@pytest.fixture(scope="module")
def walk(sample_bvh):
    return read(sample_bvh)


@pytest.fixture(scope="module")
def walk_clip(walk):
    return make_clip(walk)


def check_keys(record, n_frames_used):
    keys = np.array(record["keys"])
    first, last = record["frames_used"]
    assert last - first + 1 == n_frames_used
    assert np.all(np.diff(keys) > 0), "keys sorted and unique"
    assert keys[0] == first and keys[-1] == last, "ends included"
    assert record["n_keys"] == len(keys)
    assert record["compression_ratio"] == pytest.approx(len(keys) / n_frames_used)


def test_reference_frame_left_out_by_default_and_kept_on_request(walk):
    ex = extract(walk, method="uniform", n_keys=10)
    assert walk.reference_frame == 0
    assert ex.record["frames_used"] == [1, walk.n_frames - 1]
    ex2 = extract(walk, method="uniform", n_keys=10, keep_reference_frame=True)
    assert ex2.record["frames_used"] == [0, walk.n_frames - 1]


@pytest.mark.parametrize("embedding", ["tsne", "pca", "isomap"])
def test_curves_extract_is_deterministic_and_well_formed(walk, walk_clip, embedding):
    a = extract(walk, embedding=embedding, random_state=3, clip=walk_clip)
    b = extract(walk, embedding=embedding, random_state=3, clip=walk_clip)
    assert a.record["keys"] == b.record["keys"]
    check_keys(a.record, walk_clip.n_frames)
    assert a.Y.shape == (walk_clip.n_frames, 3)
    assert a.record["embedding"] == embedding and a.record["method"] == "curves"
    assert a.record["params"]["embedding"], "every setting that shaped the result is recorded"


def test_all_frames_as_keys_rebuild_exactly(walk_clip):
    keys = np.arange(walk_clip.n_frames)
    for rebuild in ("slerp", "linear"):
        ev = evaluate(walk_clip, keys, rebuild=rebuild)
        assert ev.errors["mae"] == 0 and ev.errors["max_abs"] == 0
        assert ev.errors["position_max_cm"] < 1e-9


def test_mae_matches_an_independent_computation(walk, walk_clip):
    ex = extract(walk, method="uniform", n_keys=12, clip=walk_clip)
    keys = ex.keys
    X = walk_clip.channels
    # independent rebuild: np.interp column by column between the key frames
    t = np.arange(X.shape[0])
    Xr = np.column_stack([np.interp(t, keys, X[keys, c]) for c in range(X.shape[1])])
    d = Xr - X
    rot = walk_clip.rotation_columns
    d[:, rot] = (d[:, rot] + 180) % 360 - 180
    assert ex.record["errors"]["mae"] == pytest.approx(np.abs(d).mean(), rel=1e-10)
    np.testing.assert_allclose(interpolate(X, keys), Xr, atol=1e-9)


def test_key_rate_and_count_budgets(walk, walk_clip):
    n = walk_clip.n_frames
    assert resolve_count(n, key_rate=0.05) == round(0.05 * n)
    ex = extract(walk, method="greedy", key_rate=0.05, clip=walk_clip)
    assert ex.record["n_keys"] == round(0.05 * n)
    for bad in (1, 0, n + 1):
        with pytest.raises(ValueError):
            extract(walk, method="uniform", n_keys=bad, clip=walk_clip)
    with pytest.raises(ValueError):
        extract(walk, method="uniform", n_keys=5, key_rate=0.1, clip=walk_clip)


def test_error_budget_in_centimetres_is_met_with_fewer_keys_when_looser(walk, walk_clip):
    tight = extract(walk, method="greedy", max_error=2.0, clip=walk_clip)
    loose = extract(walk, method="greedy", max_error=8.0, clip=walk_clip)
    assert tight.record["errors"]["position_max_cm"] <= 2.0
    assert loose.record["errors"]["position_max_cm"] <= 8.0
    assert loose.record["n_keys"] < tight.record["n_keys"]


def test_compare_uses_one_count_and_optimal_bounds_squared_error(walk):
    c = compare(walk, methods=["curves", "uniform", "greedy", "optimal"], embeddings=["pca"])
    counts = {name: r["n_keys"] for name, r in c.record["results"].items()}
    assert set(counts) == {"curves:pca", "uniform", "greedy", "optimal"}
    assert len(set(counts.values())) == 1, counts
    rmse = {name: r["rmse"] for name, r in c.record["results"].items()}
    assert all(rmse["optimal"] <= v + 1e-9 for v in rmse.values()), rmse


def test_unknown_names_are_value_errors(walk, walk_clip):
    with pytest.raises(ValueError, match="embedding"):
        extract(walk, embedding="umap", clip=walk_clip)
    with pytest.raises(ValueError, match="method"):
        extract(walk, method="magic", n_keys=4, clip=walk_clip)
    with pytest.raises(ValueError, match="features"):
        extract(walk, features="pixels", clip=walk_clip)


def test_optimal_meets_a_channel_budget_with_the_fewest_keys(walk, walk_clip):
    budget = 10.0  # degrees / file units: the largest channel error allowed
    opt = extract(walk, method="optimal", max_error=budget, error_measure="max_abs", clip=walk_clip)
    assert opt.record["errors"]["max_abs"] <= budget
    for method in ("uniform", "greedy"):
        other = extract(walk, method=method, max_error=budget, error_measure="max_abs", clip=walk_clip)
        assert other.record["errors"]["max_abs"] <= budget
        assert opt.record["n_keys"] <= other.record["n_keys"], method
    # one key fewer cannot meet the budget, whichever keys are taken
    from keyposes.selection.optimal import optimal_path

    path = optimal_path(walk_clip.channels, max_keys=opt.record["n_keys"] - 1, objective="max", norm="linf")
    assert path.errors[opt.record["n_keys"] - 1] > budget
