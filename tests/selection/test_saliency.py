"""Curve saliency: curvature, the multiscale operator, and keys at the corners of a zig-zag."""

from __future__ import annotations

import numpy as np
import pytest

from keyposes.clip import Clip
from keyposes.selection import saliency

from builders import keys_by


def trajectory_clip(points, fps=30.0):
    points = np.asarray(points, dtype=np.float64)
    positions = points[:, None, :]
    return Clip(
        channels=points.copy(),
        rotation_columns=np.zeros(3, bool),
        positions=positions,
        quaternions=None,
        joint_names=("marker",),
        fps=fps,
    )


def zigzag(corners, n_frames):
    """Constant speed along straight legs between corners at the given frames."""
    frames = np.arange(n_frames)
    knots = np.r_[0, corners, n_frames - 1]
    xs = np.arange(knots.size) * 20.0
    ys = np.where(np.arange(knots.size) % 2 == 0, 0.0, 20.0)
    return np.column_stack([np.interp(frames, knots, xs), np.interp(frames, knots, ys), np.zeros(n_frames)])


def test_curvature_of_a_circle_is_one_over_the_radius():
    t = np.linspace(0, 2 * np.pi, 400)
    circle = np.column_stack([7.0 * np.cos(t), 7.0 * np.sin(t), np.zeros_like(t)])[:, None, :]
    kappa = saliency.curvature(circle, fps=300.0)  # 33 cm/s, above the speed floor
    np.testing.assert_allclose(kappa[5:-5, 0], 1 / 7.0, rtol=1e-3)
    # a straight line and a joint at rest have none
    line = np.column_stack([t, 2 * t, -t])[:, None, :]
    assert np.max(saliency.curvature(line, fps=30.0)) < 1e-9
    assert np.max(saliency.curvature(np.zeros((50, 1, 3)), fps=30.0)) == 0.0


def test_keys_are_the_corners_of_a_zigzag():
    corners = [37, 70, 118, 151, 200]
    clip = trajectory_clip(zigzag(corners, 240))
    keys = keys_by("saliency", clip, len(corners) + 2)
    assert keys[0] == 0 and keys[-1] == 239
    np.testing.assert_allclose(keys[1:-1], corners, atol=1)
    sal = saliency.frame_saliency(clip.positions, fps=clip.fps)
    assert sal.shape == (240,) and np.all(sal >= 0)
    # the middle of the long leg is (almost) beyond every surround of its corners
    assert sal[94] < 0.02 * sal[70]
    assert np.argmax(sal) in corners


def test_too_few_peaks_are_filled_in_the_longest_gaps():
    clip = trajectory_clip(zigzag([100], 201))
    keys = keys_by("saliency", clip, 5)
    assert keys.shape == (5,) and 100 in keys
    assert np.all(np.diff(keys) > 0)
    assert np.max(np.diff(keys)) <= 100


def test_scale_and_joint_options():
    clip = trajectory_clip(zigzag([37, 70, 118], 160))
    for base_scale in (1.0, 2.5):
        keys = keys_by("saliency", clip, 5, base_scale=base_scale, joints=[0])
        np.testing.assert_allclose(keys[1:-1], [37, 70, 118], atol=2)
    with pytest.raises(ValueError, match="base_scale"):
        keys_by("saliency", clip, 5, base_scale=0)
    with pytest.raises(ValueError, match="joints"):
        keys_by("saliency", clip, 5, joints=[3])
