"""The blocked (bounded-memory) paths give the numbers of the whole-array ones; t-SNE progress and long takes."""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
import pytest

from keyposes import kinematics, metrics, reconstruction, rotations
from keyposes.embedding import embed
from keyposes.embedding.progress import TsneProgress, expected_seconds
from keyposes.embedding.subsample import embed_subsampled, stride_for, subsample_rows
from keyposes.features import make_clip, unwrapped_channels
from keyposes.io import read
from keyposes.selection.uniform import uniform_keys

FAST_TSNE = {"max_iter": 250, "early_exaggeration_iter": 50, "momentum_switch_iter": 100}


@pytest.fixture(scope="module")
def motion(sample_bvh):
    return read(sample_bvh)


@pytest.fixture(scope="module")
def clip(motion):
    return make_clip(motion)


def _old_world(local_q, translations, parents):
    """The forward kinematics before blocking: whole-array matrix stacks and matmul."""
    local_m = rotations.quat_to_matrix(local_q)
    n_frames, n_joints = local_m.shape[:2]
    world_m = np.empty_like(local_m)
    world_p = np.empty((n_frames, n_joints, 3))
    for j, p in enumerate(parents):
        if p < 0:
            world_m[:, j] = local_m[:, j]
            world_p[:, j] = translations[:, j]
        else:
            world_m[:, j] = world_m[:, p] @ local_m[:, j]
            world_p[:, j] = world_p[:, p] + np.einsum("fab,fb->fa", world_m[:, p], translations[:, j])
    return world_m, world_p


def test_forward_kinematics_is_the_same_for_every_block_size_and_matches_matmul(motion):
    q = kinematics.local_quaternions(motion)
    t = kinematics.local_translations(motion)
    parents = motion.skeleton.parents
    ref_m, ref_p = kinematics._world(q, t, parents)
    for block in (1, 7, 100, 10**6):
        m, p = kinematics._world(q, t, parents, block=block)
        np.testing.assert_array_equal(p, ref_p)
        np.testing.assert_array_equal(m, ref_m)
    old_m, old_p = _old_world(q, t, parents)
    np.testing.assert_allclose(ref_p, old_p, rtol=0, atol=1e-12 * np.abs(old_p).max())
    np.testing.assert_allclose(ref_m, old_m, rtol=0, atol=1e-12)


def test_positions_and_quaternions_in_one_pass_equal_the_separate_functions(motion, monkeypatch):
    p, q = kinematics.positions_and_quaternions(motion, scale=motion.cm_per_unit)
    np.testing.assert_array_equal(q, kinematics.local_quaternions(motion))
    np.testing.assert_array_equal(p, kinematics.joint_positions(motion) * motion.cm_per_unit)
    monkeypatch.setattr(kinematics, "BLOCK_FRAMES", 5)
    p5, q5 = kinematics.positions_and_quaternions(motion, scale=motion.cm_per_unit)
    np.testing.assert_array_equal(p5, p)
    np.testing.assert_array_equal(q5, q)


@pytest.mark.parametrize("block", [1, 3, 64, 10**6])
def test_blocked_unwrap_is_bitwise_numpy_unwrap(block, monkeypatch):
    rng = np.random.default_rng(0)
    a = np.cumsum(rng.normal(0, 120, (500, 7)), axis=0) % 360 - 180
    a[5, 0] = a[4, 0] + 180.0  # a step of exactly half a turn, both ways
    a[9, 1] = a[8, 1] - 180.0
    monkeypatch.setattr(rotations, "_BLOCK_FRAMES", block)
    np.testing.assert_array_equal(rotations.unwrap_degrees(a), np.unwrap(a, period=360.0, axis=0))


@pytest.mark.parametrize("block", [1, 3, 64, 10**6])
def test_blocked_sign_continuity_is_the_whole_array_formula(block, monkeypatch):
    rng = np.random.default_rng(1)
    q = rng.normal(size=(300, 5, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumsum(dots < 0, axis=0) % 2
    sign = np.concatenate([np.ones((1,) + dots.shape[1:]), 1.0 - 2.0 * flips], axis=0)
    monkeypatch.setattr(rotations, "_BLOCK_FRAMES", block)
    np.testing.assert_array_equal(rotations.make_continuous(q), q * sign[..., None])


def test_unwrapped_channels_equal_unwrapping_the_rotation_columns_alone(motion):
    rot = motion.skeleton.rotation_columns()
    expected = np.array(motion.values)
    expected[:, rot] = np.unwrap(expected[:, rot], period=360.0, axis=0)
    np.testing.assert_array_equal(unwrapped_channels(motion), expected)


def _old_interpolate(X, keys):
    seg, a = reconstruction._segments(keys, X.shape[0])
    a = a.reshape((-1,) + (1,) * (X.ndim - 1))
    out = (1.0 - a) * X[keys[seg]] + a * X[keys[np.minimum(seg + 1, len(keys) - 1)]]
    out[keys] = X[keys]
    return out


@pytest.mark.parametrize("block", [1, 13, 10**6])
def test_blocked_rebuilds_do_not_depend_on_the_block_size(clip, block, monkeypatch):
    keys = uniform_keys(clip.n_frames, 17)
    ref = {mode: reconstruction.rebuilt_positions(clip, keys, mode=mode) for mode in ("slerp", "linear")}
    ref_q = reconstruction.slerp_interpolate(clip.quaternions, keys)
    old = _old_interpolate(clip.channels, keys)
    np.testing.assert_array_equal(reconstruction.interpolate(clip.channels, keys), old)
    monkeypatch.setattr(reconstruction, "BLOCK_FRAMES", block)
    np.testing.assert_array_equal(reconstruction.interpolate(clip.channels, keys), old)
    np.testing.assert_array_equal(reconstruction.slerp_interpolate(clip.quaternions, keys), ref_q)
    for mode, expected in ref.items():
        np.testing.assert_array_equal(reconstruction.rebuilt_positions(clip, keys, mode=mode), expected)


def test_rebuilt_positions_equal_the_whole_array_forward_kinematics(clip):
    """Blocked rebuild == FK (old, whole-array form) of the whole rebuilt channels, to 1e-12."""
    from keyposes.motion import Motion

    keys = uniform_keys(clip.n_frames, 17)
    carrier = Motion(values=reconstruction.interpolate(clip.channels, keys), frame_time=1.0, skeleton=clip.skeleton)
    q = kinematics.local_quaternions(carrier)
    expected = _old_world(q, kinematics.local_translations(carrier), clip.skeleton.parents)[1] * clip.cm_per_unit
    expected[keys] = clip.positions[keys]
    got = reconstruction.rebuilt_positions(clip, keys, mode="linear")
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("block", [1, 7, 10**6])
def test_blocked_error_measures_do_not_depend_on_the_block_size(clip, block, monkeypatch):
    keys = uniform_keys(clip.n_frames, 17)
    X, rot = clip.channels, clip.rotation_columns
    X_r = reconstruction.interpolate(X, keys)
    P_r = reconstruction.rebuilt_positions(clip, keys)
    d_old = X_r - X
    d_old[:, rot] = metrics.angle_difference(X_r[:, rot], X[:, rot])
    a_old = np.abs(d_old)
    monkeypatch.setattr(metrics, "BLOCK_FRAMES", block)
    np.testing.assert_array_equal(metrics.channel_differences(X, X_r, rot), d_old)
    np.testing.assert_array_equal(metrics.frame_channel_error(X, X_r, rot), a_old.mean(axis=1))
    e = metrics.channel_errors(X, X_r, rot)
    assert e["mae"] == float(a_old.mean()) and e["rmse"] == float(np.sqrt(np.mean(a_old * a_old)))
    assert e["max_abs"] == float(a_old.max())
    np.testing.assert_array_equal(
        metrics.position_distances(clip.positions, P_r), np.linalg.norm(P_r - clip.positions, axis=-1)
    )


def trefoil(n_frames=120, n_features=6, seed=0):
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 2 * np.pi, n_frames, endpoint=False)
    curve = np.column_stack([np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)])
    return curve @ rng.normal(size=(3, n_features)) + 0.02 * rng.normal(size=(n_frames, n_features))


def test_tsne_reports_its_start_and_an_early_rate_and_progress_does_not_change_it():
    calls = []
    X = trefoil()
    Y = embed(X, "tsne", progress=lambda i, n: calls.append((i, n)), **FAST_TSNE)
    iterations = [i for i, _ in calls]
    assert iterations[0] == 0, "the start of the optimisation (affinities done) is reported"
    assert iterations[1] == 10, "an early report gives a rate after 10 iterations"
    assert {50, 100, 150, 200, 250} <= set(iterations) and iterations[-1] == 250
    assert iterations == sorted(iterations)
    np.testing.assert_array_equal(Y, embed(X, "tsne", **FAST_TSNE))


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_progress_estimates_from_the_measured_rate_and_is_silent_off_a_terminal():
    clock, stream = _Clock(), io.StringIO()
    quiet = TsneProgress("clip.bvh", n_frames=500, stream=stream, clock=clock)  # StringIO is no terminal
    assert not quiet.enabled
    loud = TsneProgress("clip.bvh", n_frames=500, stream=(out := io.StringIO()), enabled=True, clock=clock)
    for i, t in [(0, 2.0), (10, 3.0), (50, 7.0), (100, 12.0), (100, 12.0)]:
        clock.now = t
        quiet(i, 100)
        loud(i, 100)
    assert stream.getvalue() == ""
    assert quiet.first_estimate == loud.first_estimate == pytest.approx(10.0), "1 s per 10 iterations"
    # refined at iteration 50 from the rate after the first 10: 4 s per 40 -> 1 + 0.1 * 90 s
    assert quiet.estimate == loud.estimate == pytest.approx(10.0)
    assert loud.finished_after == pytest.approx(10.0)
    text = out.getvalue()
    assert "t-SNE on 500 frames, 100 iterations; optimisation starts after 2.0 s" in text
    assert "expected 10 s for 100 iterations" in text and "t-SNE done in 10.0 s" in text
    slow = TsneProgress("c", enabled=False, clock=clock)
    for i, t in [(0, 0.0), (10, 3.0), (50, 7.0), (100, 12.0)]:
        clock.now = t
        slow(i, 100)
    assert slow.first_estimate == pytest.approx(30.0) and slow.estimate == pytest.approx(12.0)
    assert expected_seconds(10, 1.0, 1000) == pytest.approx(100.0)
    with pytest.raises(ValueError):
        expected_seconds(0, 1.0, 10)


def test_cli_progress_only_when_asked_off_a_terminal(sample_bvh, tmp_path):
    base = [
        sys.executable,
        "-m",
        "keyposes",
        "extract",
        str(sample_bvh),
        "--max-iter",
        "60",
        "--early-exaggeration-iter",
        "20",
    ]
    silent = subprocess.run(base, capture_output=True, text=True, check=True)
    assert "t-SNE" not in silent.stderr
    shown = subprocess.run(base + ["--progress"], capture_output=True, text=True, check=True)
    assert "t-SNE on 343 frames, 60 iterations" in shown.stderr and "expected" in shown.stderr
    quiet = subprocess.run(base + ["--progress", "--quiet"], capture_output=True, text=True, check=True)
    assert "t-SNE" not in quiet.stderr


def test_subsample_rows_and_stride():
    np.testing.assert_array_equal(subsample_rows(10, 4), [0, 4, 8, 9])
    np.testing.assert_array_equal(subsample_rows(9, 4), [0, 4, 8])
    assert stride_for(100_000, 25_001) == 4 and stride_for(100, 1000) == 1
    assert len(subsample_rows(100_000, stride_for(100_000, 25_001))) <= 25_001
    with pytest.raises(ValueError):
        subsample_rows(10, 0)


def test_embed_subsampled_embeds_every_kth_frame_and_interpolates_the_rest():
    X = trefoil(121)
    np.testing.assert_array_equal(embed_subsampled(X, stride=1, **FAST_TSNE), embed(X, "tsne", **FAST_TSNE))
    rows = subsample_rows(121, 4)
    Y = embed_subsampled(X, stride=4, **FAST_TSNE)
    Y_sub = embed(X[rows], "tsne", **FAST_TSNE)
    assert Y.shape == (121, 3)
    np.testing.assert_allclose(Y.mean(axis=0), 0.0, atol=1e-12)
    offset = (Y[rows] - Y_sub)[0]
    np.testing.assert_allclose(Y[rows] - Y_sub, np.broadcast_to(offset, Y_sub.shape), atol=1e-12)
    np.testing.assert_allclose(Y[2], 0.5 * (Y[0] + Y[4]), atol=1e-12)
