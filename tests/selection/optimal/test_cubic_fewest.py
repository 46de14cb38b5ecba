"""The fewest cubic keys: brute force on small clips against the exporter's own cubic playback,
and the soundness of the root's cubic witness."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from keyposes.exporters import played_positions
from keyposes.exporters._pose import key_poses
from keyposes.features import make_clip
from keyposes.io import read
from keyposes.selection.optimal import _cubic_kernels, cubic
from keyposes.selection.optimal.position_cost import position_model

from builders import chain_motion, sample_cut


def exported_error(motion, keys) -> float:
    """Worst joint error (cm) of the glTF CUBICSPLINE export of ``keys`` as the exporter plays it."""
    kp = key_poses(motion, keys)
    played = played_positions(kp, "cubic")
    return float(np.linalg.norm(played - kp.positions_cm(kp.frame_rotations, kp.frame_translations), axis=-1).max())


def all_key_sets(n):
    for r in range(0, n - 1):
        for inner in itertools.combinations(range(1, n - 1), r):
            yield np.array((0, *inner, n - 1))


@pytest.mark.parametrize("case", ["walk", "chain0", "chain1"])
def test_fewest_cubic_keys_equal_brute_force_on_the_exported_playback(sample_bvh, case):
    motion = (
        sample_cut(sample_bvh, step=9)
        if case == "walk"
        else chain_motion(int(case[-1]), 10, root_sd=1.0, root_integrations=2, turn_deg=20, limb_deg=25)
    )
    clip = make_clip(motion)
    n = clip.n_frames
    sets = list(all_key_sets(n))
    worst = np.array([exported_error(motion, k + clip.start) for k in sets])
    sizes = np.array([len(k) for k in sets])
    model = position_model(clip)
    kernel = np.array([cubic.cubic_keys_error(model, k) for k in sets])
    np.testing.assert_allclose(kernel, worst, rtol=1e-7, atol=2e-6)  # the kernel plays what the file plays
    np.testing.assert_allclose(
        np.linalg.norm(cubic.cubic_positions(model, sets[5]) - clip.positions, axis=-1).max(), worst[5], atol=2e-6
    )
    for E in [*np.quantile(worst, [0.02, 0.2, 0.5, 0.9]), *np.sort(kernel)[[0, 7, 40]]]:
        res = cubic.fewest_cubic_keys(model, float(E))
        assert res.exact
        assert res.n_keys == sizes[kernel <= E].min(), (case, E)
        assert exported_error(motion, res.keys + clip.start) <= E + 2e-6
        # a cap keeps the budget; its count is an upper bound
        capped = cubic.fewest_cubic_keys(model, float(E), max_segment=2)
        assert capped.error <= E + 1e-9 and capped.n_keys >= res.n_keys


def test_the_root_witness_never_fires_on_a_cubic_within_the_budget():
    rng = np.random.default_rng(5)
    for trial in range(300):
        m = int(rng.integers(4, 200))
        e = float(rng.uniform(0.01, 3.0))
        u = np.arange(m + 1, dtype=float)
        coef = rng.normal(0, [1.0, 0.3, 0.01, 1e-4], (3, 4))
        root = np.stack([np.polyval(c[::-1], u) for c in coef], axis=1)
        noise = rng.normal(size=root.shape)
        noise *= rng.uniform(0, e) / np.linalg.norm(noise, axis=1, keepdims=True)
        noise[0] = 0.0  # the key itself is played exactly
        root = np.ascontiguousarray(root + noise)
        assert not _cubic_kernels._no_cubic_fits(root, 0, m, e), trial
    # and it fires where no cubic can follow: a step far larger than the budget
    step = np.zeros((40, 3))
    step[20:, 1] = 50.0
    assert _cubic_kernels._no_cubic_fits(step, 0, 39, 1.0)


def test_the_scan_stops_on_a_moving_clip(shared_data):
    clip = make_clip(read(shared_data / "cmu" / "02_01.bvh"))
    res = cubic.fewest_cubic_keys(clip, 2.0)
    n = clip.n_frames
    assert res.exact and res.error <= 2.0
    # the witness ends some scans before the clip's end (a walk's root moves): fewer segments than every pair
    assert res.segments_costed < n * (n - 1) / 2


@pytest.mark.parametrize("offset", [1, 60])
def test_cubic_frame_budgets_and_spacing_equal_brute_force(sample_bvh, offset):
    """Per-frame budgets (a planted foot on some frames) and a least spacing in the cubic
    optimum: the fewest key sets under every budget at once, over every key set of a small clip,
    played as the exporter plays the cubic keys."""
    motion = sample_cut(sample_bvh, step=9, offset=offset)
    clip = make_clip(motion)
    n, J = clip.n_frames, clip.positions.shape[1]
    sets = list(all_key_sets(n))
    model = position_model(clip)
    played = [np.linalg.norm(cubic.cubic_positions(model, k) - clip.positions, axis=-1) for k in sets]
    feet = [j for j, name in enumerate(clip.joint_names) if "Foot" in name or "Toe" in name]
    worst = max(e.max() for e in played)
    for E in (0.1 * worst, 0.3 * worst):
        F = np.full((n, J), np.inf)
        F[2:6, feet[:2]] = 0.2 * E
        F[7:9, feet[2:]] = 0.4 * E
        B = np.minimum(F, E)
        for m in (1, 2, 3):
            ok = [len(k) for k, e in zip(sets, played, strict=True) if (e <= B + 1e-9).all() and np.diff(k).min() >= m]
            if not ok:
                with pytest.raises(ValueError, match="apart"):
                    cubic.fewest_cubic_keys(clip, float(E), frame_budgets=F, min_spacing=m)
                continue
            res = cubic.fewest_cubic_keys(clip, float(E), frame_budgets=F, min_spacing=m)
            assert res.exact and np.diff(res.keys).min() >= m
            e = np.linalg.norm(cubic.cubic_positions(model, res.keys) - clip.positions, axis=-1)
            assert (e <= B + 1e-9).all()
            assert res.n_keys == min(ok), (offset, E, m)
            assert exported_error(motion, res.keys + clip.start) <= E + 2e-6
