"""The paper's characteristic-curve selector (keyposes.selection.curves)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from keyposes import Budget, Settings, SettingsError, embed, extract, inputs_for, select
from keyposes.selection.curves import (
    candidates,
    characteristic_curves,
    select_from_embedding,
)

# fps=1 turns every time option into frames, so expected frames can be written down.
FRAMES = {"fps": 1.0, "smoothing": 0}


def sine(n_frames=200, period=40.0, phase=0.0):
    t = np.arange(n_frames)
    return np.sin(2 * np.pi * t / period + phase)


def random_walks(seed, n_frames, n_curves=3):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(n_frames, n_curves)), axis=0)


def assert_valid_keys(keys, n_frames):
    assert keys.dtype.kind == "i"
    assert keys[0] == 0 and keys[-1] == n_frames - 1
    assert np.all(np.diff(keys) > 0), "keys must be sorted and unique"


# --- characteristic curves ------------------------------------------------------------------


def test_curves_are_centred_and_unsmoothed_when_asked():
    Y = random_walks(0, 150) + 7.0
    C = characteristic_curves(Y, smoothing=0)
    np.testing.assert_allclose(C.mean(axis=0), 0, atol=1e-12)
    np.testing.assert_allclose(C, Y - Y.mean(axis=0))


def test_smoothing_keeps_slow_motion_and_removes_jitter():
    fps = 120.0
    t = np.arange(600) / fps
    slow = np.sin(2 * np.pi * 1.0 * t)  # a 1 Hz gait-like swing
    jitter = 0.2 * np.random.default_rng(1).normal(size=t.size)
    C = characteristic_curves((slow + jitter)[:, None], fps=fps)[:, 0]
    assert np.abs(C - slow).std() < 0.3 * jitter.std()
    assert np.ptp(C) > 0.9 * np.ptp(slow)


def test_smoothing_width_is_a_time_not_a_frame_count():
    # The same motion captured at 60 and 120 fps gives the same curve at shared instants.
    t120 = np.arange(480) / 120.0
    y120 = np.sin(2 * np.pi * 2.0 * t120) + 0.5 * np.sin(2 * np.pi * 7.0 * t120)
    c120 = characteristic_curves(y120, smoothing=0.05, fps=120.0)[::2, 0]
    c60 = characteristic_curves(y120[::2], smoothing=0.05, fps=60.0)[:, 0]
    interior = slice(10, -10)
    np.testing.assert_allclose(c60[interior], c120[interior], atol=0.02)


def test_input_is_not_modified():
    Y = random_walks(2, 100)
    before = Y.copy()
    select_from_embedding(Y, n_keys=10)
    characteristic_curves(Y)
    np.testing.assert_array_equal(Y, before)


# --- candidates -----------------------------------------------------------------------------


def test_zero_crossings_of_a_sine_are_at_the_half_periods():
    frames, prominence = candidates(sine(), kinds=("zero_crossings",), min_gap=1, **FRAMES)
    np.testing.assert_array_equal(frames, [0, *range(20, 200, 20), 199])
    # every interior crossing separates two full lobes of height 1 (range 2)
    np.testing.assert_allclose(prominence[1:-1], 0.5, atol=0.01)
    assert np.all(np.isinf(prominence[[0, -1]]))


def test_zero_crossing_between_samples_goes_to_the_nearer_sample():
    y = np.array([3.0, 2.0, 1.0, 0.2, -0.9, -2.0, -3.0, -2.0, -0.3, 1.4, 3.0])
    y = y - y.mean()  # candidates centre the curve: keep the crossings where they are
    frames, _ = candidates(y, kinds=("zero_crossings",), min_gap=1, **FRAMES)
    expected = [i if abs(y[i]) < abs(y[i + 1]) else i + 1 for i in np.flatnonzero(np.diff(np.sign(y)))]
    np.testing.assert_array_equal(frames, [0, *expected, y.size - 1])


def test_extrema_of_a_sine_are_its_peaks_and_troughs():
    frames, prominence = candidates(sine(), kinds=("extrema",), min_gap=1, **FRAMES)
    np.testing.assert_array_equal(frames, [0, *range(10, 200, 20), 199])
    # interior peaks of a sine have topographic prominence 2 = its range
    np.testing.assert_allclose(prominence[2:-2], 1.0, atol=1e-3)


def test_extrema_of_a_bump_curve_with_known_prominences():
    t = np.arange(300.0)
    y = 3 * np.exp(-(((t - 80) / 12) ** 2)) + 1 * np.exp(-(((t - 200) / 12) ** 2))
    frames, prominence = candidates(y, kinds=("extrema",), min_gap=1, **FRAMES)
    assert frames.size == 5 and frames[[0, 1, 3, 4]].tolist() == [0, 80, 200, 299]
    assert 120 <= frames[2] <= 160  # the valley floor between the bumps
    by_frame = dict(zip(frames.tolist(), prominence.tolist(), strict=False))
    assert by_frame[80] == pytest.approx(1.0, abs=1e-3)  # the highest peak: its full height / range
    assert by_frame[200] == pytest.approx(1 / 3, abs=1e-2)  # the smaller one: its own height
    # the valley between them is flat at 0: to reach lower ground from it one must climb
    # over a bump, the smaller of which is 1 high, so its prominence is 1 / range
    assert by_frame[int(frames[2])] == pytest.approx(1 / 3, abs=1e-2)


def test_inflections_of_a_sine_are_its_zero_crossings():
    inflections, _ = candidates(sine(), kinds=("inflections",), min_gap=1, **FRAMES)
    crossings, _ = candidates(sine(), kinds=("zero_crossings",), min_gap=1, **FRAMES)
    assert inflections.size == crossings.size
    assert np.abs(inflections - crossings).max() <= 1


def test_dithering_near_zero_gives_weak_crossings():
    y = np.concatenate([sine(80, 80), 0.01 * sine(40, 10), -sine(80, 80)])
    frames, prominence = candidates(y, kinds=("zero_crossings",), min_gap=1, **FRAMES)
    strong = frames[prominence > 0.1]
    weak = frames[(prominence < 0.1)]
    assert strong.tolist() == [0, 40, 160, 199]
    assert weak.size >= 3 and np.all((weak >= 78) & (weak <= 122))


def test_fusing_keeps_the_more_prominent_candidate():
    t = np.arange(200.0)
    # a tall peak at 100 and a small one at 108: within a 10-frame gap only 100 survives
    y = 3 * np.exp(-(((t - 100) / 2) ** 2)) + 0.5 * np.exp(-(((t - 108) / 1.5) ** 2))
    loose, _ = candidates(y, kinds=("extrema",), min_gap=1, **FRAMES)
    fused, _ = candidates(y, kinds=("extrema",), min_gap=10, **FRAMES)
    assert {100, 108} <= set(loose.tolist())
    assert 100 in fused and not np.any((fused > 100) & (fused < 110))


def test_candidates_pool_all_curves():
    Y = np.column_stack([sine(), sine(phase=0.7), sine(period=25)])
    pooled, _ = candidates(Y, kinds=("extrema",), min_gap=1, **FRAMES)
    for d in range(3):
        one, _ = candidates(Y[:, d], kinds=("extrema",), min_gap=1, **FRAMES)
        assert set(one.tolist()) <= set(pooled.tolist())


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="inflections"):
        candidates(sine(), kinds=("corners",))


# --- selection ------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), n_frames=st.integers(2, 400), data=st.data())
def test_keys_are_sorted_unique_with_ends_and_exact_when_counted(seed, n_frames, data):
    Y = random_walks(seed, n_frames)
    keys = select_from_embedding(Y)
    assert_valid_keys(keys, n_frames)
    n_keys = data.draw(st.integers(2, n_frames))
    counted = select_from_embedding(Y, n_keys=n_keys)
    assert_valid_keys(counted, n_frames)
    assert counted.size == n_keys


@pytest.mark.parametrize("min_gap", [0.05, 0.15, 0.3])
def test_min_gap_is_respected(min_gap):
    fps = 120.0
    Y = random_walks(3, 1000)
    keys = select_from_embedding(Y, min_gap=min_gap, fps=fps, smoothing=0)
    assert np.diff(keys).min() >= round(min_gap * fps)


def test_counted_keys_are_the_most_prominent_candidates():
    Y = random_walks(4, 800)
    free = select_from_embedding(Y)
    frames, prominence = candidates(Y)
    assert np.array_equal(free, frames)
    previous = np.array([0, 799])
    for n_keys in range(2, free.size + 1, 5):
        keys = select_from_embedding(Y, n_keys=n_keys)
        assert set(keys.tolist()) <= set(free.tolist())
        assert set(previous.tolist()) <= set(keys.tolist()), "a larger budget keeps the smaller's keys"
        dropped = np.setdiff1d(free, keys)
        kept_prom = prominence[np.isin(frames, keys)]
        if dropped.size:
            assert prominence[np.isin(frames, dropped)].max() <= kept_prom.min()
        previous = keys


def test_more_keys_than_candidates_are_filled_to_the_exact_count():
    Y = sine(300)  # few candidates on one smooth curve
    free = select_from_embedding(Y, fps=1.0, min_gap=5)
    for n_keys in (free.size + 1, free.size + 30, 150, 300):
        keys = select_from_embedding(Y, n_keys=n_keys, fps=1.0, min_gap=5)
        assert keys.size == n_keys
        assert set(free.tolist()) <= set(keys.tolist())
    np.testing.assert_array_equal(select_from_embedding(Y, n_keys=300), np.arange(300))


def test_a_flat_embedding_still_gives_its_ends_and_any_count():
    Y = np.zeros((50, 3))
    np.testing.assert_array_equal(select_from_embedding(Y), [0, 49])
    keys = select_from_embedding(Y, n_keys=7)
    assert keys.size == 7
    assert np.diff(keys).max() <= 2 * 49 / 6, "gap splitting spreads the keys"


@pytest.mark.parametrize("n_keys", [0, 1, 101, 2.5, True])
def test_bad_key_counts_are_refused(n_keys):
    with pytest.raises(ValueError, match="n_keys"):
        select_from_embedding(random_walks(5, 100), n_keys=n_keys)


def test_selection_is_deterministic():
    Y = random_walks(6, 500)
    np.testing.assert_array_equal(select_from_embedding(Y), select_from_embedding(Y.copy()))
    np.testing.assert_array_equal(select_from_embedding(Y, n_keys=40), select_from_embedding(Y, n_keys=40))


def test_key_rate_follows_time_not_frame_rate():
    # The same smooth motion at 120 and 240 fps yields about the same number of keys.
    def motion(fps):
        t = np.arange(int(6 * fps)) / fps
        return np.column_stack([np.sin(2 * np.pi * 0.9 * t), np.cos(2 * np.pi * 1.3 * t), np.sin(2 * np.pi * 2.1 * t)])

    n120 = select_from_embedding(motion(120.0), fps=120.0).size
    n240 = select_from_embedding(motion(240.0), fps=240.0).size
    assert abs(n120 - n240) <= max(2, 0.1 * n120)


# --- on the bundled clip (through the library's front door) ----------------------------------


def curves_keys(clip, n_keys=None, embedding="pca", **options):
    Y = embed(clip.feature_matrix("channels"), embedding)
    return select(inputs_for(clip, "curves", embedding=Y), "curves", Budget(n_keys=n_keys), **options)


def test_select_on_a_clip_with_pca(sample_clip):
    keys = curves_keys(sample_clip)
    assert_valid_keys(keys, sample_clip.n_frames)
    # The paper's walk: 16 keys in 343 frames (4.6 %); PCA curves land near that too.
    assert 0.03 <= keys.size / sample_clip.n_frames <= 0.065
    counted = curves_keys(sample_clip, n_keys=16)
    assert counted.size == 16 and set(counted.tolist()) <= set(keys.tolist()) | {0, 342}


def test_extract_refuses_bad_counts_before_embedding(sample_motion, sample_clip, monkeypatch):
    import keyposes.pipeline

    def no_embedding(*args, **kwargs):
        raise AssertionError("embedded before checking the count")

    monkeypatch.setattr(keyposes.pipeline, "embed", no_embedding)
    with pytest.raises(SettingsError, match="between 2"):
        extract(sample_motion, Settings(budget=Budget(n_keys=sample_clip.n_frames + 1)), clip=sample_clip)


def test_options_go_to_the_right_stage(sample_clip):
    wide = curves_keys(sample_clip, min_gap=0.5)
    assert np.diff(wide).min() >= round(0.5 * sample_clip.fps)
    with pytest.raises(SettingsError, match="takes no option perplexity"):
        Settings(selector_options={"perplexity": 30})
    with pytest.raises(SettingsError, match="kind"):
        Settings(selector_options={"kinds": ("extrema", "peaks")})


@pytest.mark.slow
def test_default_ratio_on_the_sample_walk(sample_motion, sample_clip):
    # The default method (t-SNE, paper settings) on CMU 02_01: the paper reports 4.6 %.
    keys = extract(sample_motion, clip=sample_clip).key_rows
    assert_valid_keys(keys, sample_clip.n_frames)
    assert 0.035 <= keys.size / sample_clip.n_frames <= 0.055
    np.testing.assert_array_equal(keys, extract(sample_motion, clip=sample_clip).key_rows)
