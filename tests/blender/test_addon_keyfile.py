"""The add-on's reader of keyposes exports and its Hermite-to-Bezier handles (no Blender needed)."""

from __future__ import annotations

import numpy as np
import pytest

import keyposes
from keyposes.exporters import export
from keyposes.exporters._pose import key_poses
from keyposes.exporters._tangents import evaluate_cubic, fit_tangents

from builders import addon_module

keyfile = addon_module("keyfile")

KEYS = np.array([1, 23, 40, 81, 150, 343])


@pytest.fixture(scope="module")
def motion(sample_bvh):
    return keyposes.read(sample_bvh)


@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".usda"])
def test_record_of_every_export(motion, tmp_path, suffix):
    pytest.importorskip("pxr" if suffix == ".usda" else "pygltflib")
    path = tmp_path / f"walk{suffix}"
    export(motion, KEYS, path)
    kf = keyfile.read_key_file(path)
    assert kf.fps == pytest.approx(motion.fps) and kf.keys == tuple(KEYS) and kf.first_frame == KEYS[0]
    assert kf.interpolation == "linear"
    if suffix != ".usda":
        rot = [s for s in kf.samplers if s.path == "rotation"]
        assert len(rot) == motion.skeleton.n_joints
        kp = key_poses(motion, KEYS)
        np.testing.assert_allclose(rot[0].times, kp.times, atol=1e-6)
        np.testing.assert_allclose(rot[0].values, kp.rotations[:, 0][:, [1, 2, 3, 0]], atol=1e-6)


def test_cubic_tangents_are_the_files(motion, tmp_path):
    pytest.importorskip("pygltflib")
    path = tmp_path / "walk.glb"
    export(motion, KEYS, path, interpolation="cubic")
    kf = keyfile.read_key_file(path)
    kp = key_poses(motion, KEYS)
    root = next(s for s in kf.samplers if s.path == "translation")
    a, b = fit_tangents(kp.key_rows, kp.frame_translations[:, 0], kp.frame_time)
    np.testing.assert_allclose(root.in_tangents, a, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(root.out_tangents, b, rtol=1e-5, atol=1e-6)


def _bezier(p0, p1, p2, p3, u):
    return (
        ((1 - u) ** 3)[:, None] * p0
        + (3 * u * (1 - u) ** 2)[:, None] * p1
        + (3 * u**2 * (1 - u))[:, None] * p2
        + (u**3)[:, None] * p3
    )


def test_handles_at_one_third_are_the_hermite_curve():
    rng = np.random.default_rng(3)
    frames = np.array([0.0, 7.0, 9.0, 30.0])
    values, a, b = rng.normal(size=(3, 4))
    left, right = keyfile.bezier_handles(frames, values, a, b)
    u = np.linspace(0, 1, 11)
    for k in range(3):
        p = [np.array([frames[k], values[k]]), right[k], left[k + 1], np.array([frames[k + 1], values[k + 1]])]
        xy = _bezier(*p, u)
        np.testing.assert_allclose(xy[:, 0], frames[k] + u * (frames[k + 1] - frames[k]), atol=1e-12)
        # Hermite with slopes per frame = glTF tangents per second with 1 s frames
        want = evaluate_cubic(frames, values, a, b, xy[:, 0])
        np.testing.assert_allclose(xy[:, 1], want, atol=1e-12)


def test_scene_rate_is_the_clip_rate():
    for fps in (120.00048000192001, 30.0, 29.97, 24.0, 59.94):
        whole, base = keyfile.scene_rate(fps)
        assert isinstance(whole, int) and whole / base == pytest.approx(fps, rel=1e-12)
    with pytest.raises(keyfile.KeyFileError, match="positive"):
        keyfile.scene_rate(0.0)


def test_refusals_name_the_file(tmp_path):
    bad = tmp_path / "plain.gltf"
    bad.write_text('{"asset": {"version": "2.0"}, "scenes": [{}]}')
    with pytest.raises(keyfile.KeyFileError, match=r"plain.gltf: not a keyposes export"):
        keyfile.read_key_file(bad)
    broken = tmp_path / "broken.gltf"
    broken.write_text('{"asset":\n {')
    with pytest.raises(keyfile.KeyFileError, match=r"broken.gltf: not valid glTF JSON \(line 2"):
        keyfile.read_key_file(broken)
    short = tmp_path / "short.glb"
    short.write_bytes(b"glTF\x02\x00\x00\x00")
    with pytest.raises(keyfile.KeyFileError, match=r"short.glb: truncated .glb header"):
        keyfile.read_key_file(short)
    with pytest.raises(keyfile.KeyFileError, match=r"unknown key pose file type '.fbx'"):
        keyfile.read_key_file(tmp_path / "a.fbx")
    with pytest.raises(keyfile.KeyFileError, match=r"missing.usda: "):
        keyfile.read_key_file(tmp_path / "missing.usda")
