"""Embeddings (keyposes.embedding): t-SNE with the paper's settings, PCA, Isomap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from keyposes.embedding import (
    EMBEDDINGS,
    ISOMAP_DEFAULTS,
    TSNE_DEFAULTS,
    embed,
    embedding_params,
    min_frames,
)

# A short t-SNE run: the full 1000 iterations cost seconds even on a few hundred frames.
FAST_TSNE = {"max_iter": 250, "early_exaggeration_iter": 50, "momentum_switch_iter": 100}


def options_for(method):
    return FAST_TSNE if method == "tsne" else {}


def trefoil(n_frames=300, n_features=12, noise=0.02, seed=0):
    """A smooth closed curve (a trefoil knot) embedded in n_features dimensions."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 2 * np.pi, n_frames, endpoint=False)
    curve = np.column_stack([np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)])
    mix = rng.normal(size=(3, n_features))
    return curve @ mix + noise * rng.normal(size=(n_frames, n_features))


def neighbour_overlap(X, Y, k=10):
    """Mean fraction of each point's k nearest neighbours in X that are also among its k in Y."""
    nx = cKDTree(X).query(X, k + 1)[1][:, 1:]
    ny = cKDTree(Y).query(Y, k + 1)[1][:, 1:]
    return np.mean([len(set(a) & set(b)) / k for a, b in zip(nx, ny, strict=False)])


@pytest.mark.parametrize("method", EMBEDDINGS)
def test_shape_centred_and_finite(method):
    X = trefoil(200)
    Y = embed(X, method, **options_for(method))
    assert Y.shape == (200, 3)
    assert Y.dtype == np.float64 and np.all(np.isfinite(Y))
    np.testing.assert_allclose(Y.mean(axis=0), 0, atol=1e-9 * max(1.0, np.abs(Y).max()))
    assert np.all(Y.std(axis=0) > 0)


@pytest.mark.parametrize("method", EMBEDDINGS)
def test_same_seed_same_result_and_input_untouched(method):
    X = trefoil(150, seed=1)
    before = X.copy()
    a = embed(X, method, random_state=7, **options_for(method))
    b = embed(X, method, random_state=7, **options_for(method))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(X, before)


@pytest.mark.parametrize("n_components", [1, 2])
def test_other_dimensions(n_components):
    X = trefoil(120)
    for method in EMBEDDINGS:
        assert embed(X, method, n_components=n_components, **options_for(method)).shape == (120, n_components)


def test_tsne_keeps_neighbours():
    X = trefoil(300)
    Y = embed(X, "tsne", **FAST_TSNE)
    kept = neighbour_overlap(X, Y)
    # Random points would share about k / n = 3 % of neighbours.
    assert kept > 0.6
    # ... and neighbours in time (the curve's parameter) stay near in the embedding.
    step = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    spread = np.linalg.norm(Y - Y.mean(axis=0), axis=1).mean()
    assert np.median(step) < 0.1 * spread


def test_tsne_defaults_are_the_papers():
    assert TSNE_DEFAULTS["perplexity"] == 30
    assert TSNE_DEFAULTS["max_iter"] == 1000
    assert TSNE_DEFAULTS["early_exaggeration"] == 4 and TSNE_DEFAULTS["early_exaggeration_iter"] == 100
    assert TSNE_DEFAULTS["n_jobs"] is None and TSNE_DEFAULTS["standardize"] is False


def test_tsne_iterations_matter_and_zero_iterations_is_the_scaled_pca_start():
    X = trefoil(150)
    start = embed(X, "tsne", max_iter=0, early_exaggeration_iter=0)
    # openTSNE's PCA initialisation: the first principal components, scaled to std 1e-4
    assert start[:, 0].std() == pytest.approx(1e-4, rel=1e-3)
    pca = embed(X, "pca")
    for d in range(3):
        assert abs(np.corrcoef(start[:, d], pca[:, d])[0, 1]) > 0.99
    assert not np.allclose(embed(X, "tsne", **FAST_TSNE), start)


def test_tsne_short_clip_lowers_the_perplexity_instead_of_failing():
    Y = embed(trefoil(40), "tsne", **FAST_TSNE)
    assert Y.shape == (40, 3) and np.all(np.isfinite(Y))


def test_progress_is_reported_and_quiet_by_default(capsys):
    calls = []
    embed(trefoil(100), "tsne", progress=lambda i, n: calls.append((i, n)), progress_every=25, **FAST_TSNE)
    iterations = [i for i, _ in calls]
    assert all(n == 250 for _, n in calls)
    assert iterations == sorted(iterations) and iterations[-1] == 250
    assert {25, 50, 75, 100, 125} <= set(iterations), "counted across the exaggeration and momentum phases"
    embed(trefoil(100), "tsne", **FAST_TSNE)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    done = []
    embed(trefoil(100), "pca", progress=lambda i, n: done.append((i, n)))
    assert done == [(1, 1)]


def test_standardize_makes_the_result_independent_of_column_units():
    X = trefoil(150)
    scaled = X * np.array([1000.0, 0.001] + [1.0] * (X.shape[1] - 2))
    a = embed(X, "pca", standardize=True)
    b = embed(scaled, "pca", standardize=True)
    np.testing.assert_allclose(np.abs(a), np.abs(b), atol=1e-8)
    raw = embed(scaled, "pca")
    # without it the 1000x column dominates the first component
    assert abs(np.corrcoef(raw[:, 0], scaled[:, 0])[0, 1]) > 0.999


def test_standardize_tolerates_constant_columns():
    X = np.column_stack([trefoil(100), np.full(100, 5.0)])
    assert np.all(np.isfinite(embed(X, "pca", standardize=True)))


def test_pca_components_are_ordered_by_variance():
    var = embed(trefoil(200), "pca").var(axis=0)
    assert np.all(np.diff(var) <= 0)


def test_isomap_long_clips_are_fitted_on_a_subsample():
    X = trefoil(400, noise=0.0)
    Y = embed(X, "isomap", max_fit_frames=100)
    assert Y.shape == (400, 3) and np.all(np.isfinite(Y))
    # frames placed by transform() land between their fitted neighbours in time
    step = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    assert np.median(step) < 0.1 * np.linalg.norm(Y, axis=1).mean()
    assert ISOMAP_DEFAULTS["max_fit_frames"] >= 1200  # the paper's clips (<= 1199 frames) fit whole


def test_isomap_is_reproducible_and_leaves_the_global_generator_alone():
    X = trefoil(300)
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a = embed(X, "isomap")
    assert np.array_equal(np.random.get_state()[1], before)
    np.random.seed(7)
    b = embed(X, "isomap")
    np.testing.assert_array_equal(a, b)


def test_pca_matches_scikit_learn():
    from sklearn.decomposition import PCA

    X = trefoil(200)
    ours = embed(X, "pca")
    ref = PCA(n_components=3).fit_transform(X)
    np.testing.assert_allclose(np.abs(ours), np.abs(ref), atol=1e-9)


def test_isomap_bad_neighbours_are_refused_and_short_clips_lower_them():
    with pytest.raises(ValueError, match="n_neighbors must be at least 1"):
        embed(trefoil(50), "isomap", n_neighbors=0)
    with pytest.raises(ValueError, match=r"max_fit_frames must be .* at least n_neighbors \+ 2 \(12\)"):
        embed(trefoil(50), "isomap", max_fit_frames=11)
    # like the t-SNE perplexity, n_neighbors is lowered to n_frames - 1 on a short clip
    X = trefoil(50)
    np.testing.assert_array_equal(embed(X, "isomap", n_neighbors=50), embed(X, "isomap", n_neighbors=49))


@pytest.mark.parametrize("method", EMBEDDINGS)
@pytest.mark.parametrize("n_frames", [20, 5])
def test_short_clips_with_many_features_embed(method, n_frames):
    # 96 channels (a CMU skeleton) and fewer frames than the t-SNE PCA pre-reduction's 30
    # dimensions: the pre-reduction is capped at n_frames - 1 and n_neighbors at n_frames - 1
    X = trefoil(n_frames, n_features=96)
    Y = embed(X, method, **options_for(method))
    assert Y.shape == (n_frames, 3) and np.all(np.isfinite(Y))
    assert min_frames(method) <= 5


@pytest.mark.parametrize(
    "method, n_frames, words",
    [
        ("tsne", 4, "4 frames are too few for a 3-D t-SNE embedding (needs at least 5)"),
        ("tsne", 1, "1 frame is too few for a 3-D t-SNE embedding (needs at least 5)"),
        ("tsne", 0, "0 frames are too few for a 3-D t-SNE embedding (needs at least 5)"),
        ("pca", 3, "3 frames are too few for a 3-D PCA embedding (needs at least 4)"),
        ("isomap", 3, "3 frames are too few for a 3-D Isomap embedding (needs at least 4)"),
        ("isomap", 0, "0 frames are too few for a 3-D Isomap embedding (needs at least 4)"),
    ],
)
def test_too_few_frames_say_how_many_are_needed(method, n_frames, words):
    with pytest.raises(ValueError) as info:
        embed(np.zeros((n_frames, 96)), method)
    assert str(info.value) == words
    assert min_frames(method) == int(words.rsplit(" ", 1)[1].rstrip(")"))
    assert min_frames("pca", n_components=1) == 2


@pytest.mark.parametrize(
    "option, words",
    [
        ({"perplexity": 0}, "perplexity must be positive"),
        ({"perplexity": -5.0}, "perplexity must be positive"),
        ({"perplexity": "thirty"}, "perplexity must be a number"),
        ({"max_iter": 0}, r"max_iter \(total iterations, 0\) must be at least early_exaggeration_iter \(100\)"),
        ({"max_iter": -1, "early_exaggeration_iter": 0}, "max_iter .* must be 0 or more"),
        ({"early_exaggeration_iter": -1}, "early_exaggeration_iter .* must be 0 or more"),
        ({"max_iter": 2.5}, "max_iter must be a whole number"),
        ({"learning_rate": 0}, "learning_rate must be a positive number or 'auto'"),
        ({"learning_rate": "fast"}, "learning_rate must be a positive number or 'auto'"),
        ({"early_exaggeration": 0}, "early_exaggeration must be positive"),
        ({"theta": -0.1}, r"theta \(Barnes-Hut accuracy\) must be 0 or more"),
        ({"n_jobs": 0}, "n_jobs must not be 0"),
        ({"initial_dims": 0}, "initial_dims .* must be at least 1"),
        ({"initial_dims": 2}, r"initial_dims .* must be at least n_components \(3\)"),
        ({"final_momentum": 1.0}, r"final_momentum must be in \[0, 1\)"),
    ],
)
def test_bad_tsne_options_are_named(option, words):
    with pytest.raises(ValueError, match=words):
        embed(trefoil(50), "tsne", **option)
    if "initial_dims" not in option or option["initial_dims"] != 2:  # needs n_components
        with pytest.raises(ValueError, match=words):
            embedding_params("tsne", **option)


def test_good_edge_options_are_accepted():
    X = trefoil(60)
    assert embed(X, "tsne", learning_rate="auto", theta=0.0, n_jobs=-1, **FAST_TSNE).shape == (60, 3)
    assert embed(X, "tsne", max_iter=0, early_exaggeration_iter=0).shape == (60, 3)


def test_unknown_method_lists_the_choices():
    with pytest.raises(ValueError, match="tsne, pca, isomap"):
        embed(trefoil(50), "umap")


def test_unknown_option_is_refused():
    with pytest.raises(ValueError, match="perplexity"):
        embed(trefoil(50), "tsne", perplexty=30)
    with pytest.raises(ValueError, match="unknown option"):
        embed(trefoil(50), "pca", n_neighbors=5)


@pytest.mark.parametrize("bad", [np.zeros(10), np.full((20, 3), np.nan)])
def test_bad_input_is_refused(bad):
    with pytest.raises(ValueError):
        embed(bad, "pca")


@pytest.mark.slow
def test_tsne_on_the_sample_walk_keeps_neighbours(sample_bvh):
    from keyposes import features, io

    X = features.make_clip(io.read(sample_bvh)).feature_matrix("channels")
    Y = embed(X, "tsne")
    assert neighbour_overlap(X, Y) > 0.5
    # the walk is periodic: the embedding is a closed-ish loop, consecutive frames stay close
    step = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    assert np.quantile(step, 0.95) < 0.1 * np.ptp(Y, axis=0).max()


def test_embedding_params_record_the_effective_settings():
    import json

    params = embedding_params("tsne", perplexity=20, progress=print)
    assert params["method"] == "tsne" and params["n_components"] == 3
    assert params["perplexity"] == 20 and params["max_iter"] == TSNE_DEFAULTS["max_iter"]
    assert "progress" not in params
    json.dumps(params)
    assert embedding_params("isomap")["n_neighbors"] == ISOMAP_DEFAULTS["n_neighbors"]
    with pytest.raises(ValueError, match="unknown option"):
        embedding_params("pca", perplexity=30)


@pytest.mark.slow
def test_tsne_keys_do_not_depend_on_what_was_imported_before():
    """threadpoolctl limits only the BLAS libraries already loaded: an embedding must not change
    with the imports that happened before it (the first fix: 16 keys in a fresh process, 14
    after scipy.signal was imported, on the sample walk)."""
    import json
    import subprocess
    import sys

    code = (
        "import keyposes as kp, json; m = kp.read(kp.sample_path()); "
        "print(json.dumps(list(kp.extract(m, kp.Settings(embedding_options={'max_iter': 300})).result.keys)))"
    )
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    first = "import scipy.signal, scipy.ndimage, sklearn.decomposition; "
    primed = subprocess.run([sys.executable, "-c", first + code], capture_output=True, text=True, check=True)
    assert json.loads(fresh.stdout) == json.loads(primed.stdout)
