"""The add-on's budget holds as Blender plays the result, on Blender's own BVH import.

Runs where ``bpy`` is installed. The dance (CMU 05_02, ``../shared/data``) is the clip where
the add-on used to miss: its Euler curves wrap at +-180 degrees (RightFoot) and a quaternion
import flips signs. Every check is on the armature as Blender evaluates it at every frame.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import REPO

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_eval as be  # noqa: E402

from keyposes import Budget, Settings, extract  # noqa: E402


def _import(path, mode):
    return be.import_bvh(path, mode)


def _heads_cm(obj, frames):
    pbones = list(obj.pose.bones)
    out = np.empty((len(frames), len(pbones), 3))
    for i, f in enumerate(frames):
        bpy.context.scene.frame_set(int(f))
        out[i] = [tuple(pb.head) for pb in pbones]
    return out * 100.0  # armature units are metres here (global_scale from keyposes' unit)


def _reduce(obj, source, **options):
    obj.animation_data.action = source
    bpy.ops.keyposes.reduce_to_key_poses(frame_start=2, budget="ERROR", **options)
    action = obj.animation_data.action
    assert action is not source
    return action, dict(action["keyposes"])


@pytest.fixture(scope="module")
def dance(shared_data):
    path = shared_data / "cmu" / "05_02.bvh"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return path


@pytest.mark.parametrize("mode", ["NATIVE", "QUATERNION"])
def test_dance_within_budget_as_blender_plays(blender_addon, dance, mode):
    motion, obj, source = _import(dance, mode)
    if mode == "NATIVE":
        # wrapped Euler curves, as Blender's BVH import gives them on other clips: whole turns
        # added over stretches of frames (the same rotations, so the same poses)
        for fc in be.action_fcurves(source):
            if fc.data_path.endswith("rotation_euler"):
                for k in fc.keyframe_points:
                    if (int(k.co[0]) // 150) % 2:
                        k.co[1] += 2 * np.pi * (1 if fc.array_index != 1 else -1)
                fc.update()
    else:
        # quaternion signs flipped over stretches of frames, as Blender's BVH import flips them
        # on other clips (q and -q: the same poses)
        for fc in be.action_fcurves(source):
            if fc.data_path.endswith("rotation_quaternion"):
                for k in fc.keyframe_points:
                    if (int(k.co[0]) // 150) % 2:
                        k.co[1] = -k.co[1]
                fc.update()
    frames = np.arange(2, int(source.frame_range[1]) + 1)
    original = _heads_cm(obj, frames)
    action, info = _reduce(obj, source, max_error_cm=2.0, method="exact")
    played = _heads_cm(obj, frames)
    err = np.linalg.norm(played - original, axis=-1).max()
    assert err <= 2.0, f"the add-on's keys play {err:.3f} cm for a 2 cm budget"
    assert info["played_error_cm"] == pytest.approx(err, abs=1e-6)
    got = {f - 1 for f in info["frames"]}  # Blender frame f is BVH frame f - 1
    if mode == "QUATERNION":
        # every bone in quaternion mode: the library's exact optimum of the nlerp rebuild, which is
        # what Blender plays, so the repair adds (next to) nothing
        lib = extract(
            motion, Settings(method="optimal", rebuild="nlerp", budget=Budget(max_error=2.0, measure="position_max_cm"))
        )
        assert set(lib.result.keys) <= got and len(got) <= lib.result.n_keys + 2
    else:
        # Euler bones blend their angles, which moves further from the pose between keys than
        # slerp: the library's keys are repaired, within a small factor of its count
        lib = extract(motion, Settings(method="optimal", budget=Budget(max_error=2.0, measure="position_max_cm")))
        assert lib.result.n_keys <= len(got) <= 2 * lib.result.n_keys


def test_bezier_within_budget_and_fewer_keys(blender_addon, dance):
    _, obj, source = _import(dance, "NATIVE")
    frames = np.arange(2, int(source.frame_range[1]) + 1)
    original = _heads_cm(obj, frames)
    _, linear = _reduce(obj, source, max_error_cm=2.0, method="exact")
    _, bezier = _reduce(obj, source, max_error_cm=2.0, method="exact", interpolation="BEZIER")
    err = np.linalg.norm(_heads_cm(obj, frames) - original, axis=-1).max()
    assert err <= 2.0
    assert bezier["n_keys"] < linear["n_keys"]


def test_never_reports_success_over_budget(blender_addon, sample_bvh, monkeypatch):
    """A model of the playback that is wrong (here: one that calls every key set perfect, as a
    constraint or driver the model cannot see would) must not end in success over the budget:
    Blender's evaluation catches it, the tighter searches run, and nothing is written."""
    _, obj, source = _import(sample_bvh, "QUATERNION")
    module = next(m for name, m in sys.modules.items() if name.endswith("keyposes_reduce.played"))
    real = module.played_heads

    def blind(ch, rest_local, parents, keys, interpolation="LINEAR"):
        return real(ch, rest_local, parents, np.arange(ch.locations.shape[0]), interpolation)

    monkeypatch.setattr(module, "played_heads", blind)
    n_actions = len(bpy.data.actions)
    obj.animation_data.action = source
    with pytest.raises(RuntimeError, match=r"over the 1.0 cm budget|exceed"):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=2, budget="ERROR", max_error_cm=1.0, method="optimal")
    assert obj.animation_data.action == source and len(bpy.data.actions) == n_actions


def test_exact_without_the_library_says_how_to_install_it(blender_addon, sample_bvh, monkeypatch):
    _, obj, source = _import(sample_bvh, "QUATERNION")
    monkeypatch.setitem(sys.modules, "keyposes.motion", None)  # as if keyposes were not installed
    obj.animation_data.action = source
    missing = r"needs the keyposes library in Blender's Python: .* -m pip install keyposes"
    with pytest.raises(RuntimeError, match=missing):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=2, budget="ERROR", max_error_cm=2.0, method="exact")
    assert obj.animation_data.action == source
