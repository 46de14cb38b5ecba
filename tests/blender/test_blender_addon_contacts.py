"""The add-on's key constraints (issue 19) in Blender: forced frames, the least spacing, keys at
contacts, the foot drift, and the contact spans stored on the new action.

Runs where ``bpy`` is installed. CMU 02_01 (a walk) imported by Blender's BVH importer in
quaternion mode; every error below is the armature as Blender evaluates it at every frame.
BVH frame ``f`` is Blender frame ``f + 1``, and frame 0 (the T-pose keyposes leaves out) is
left out here too (``frame_start=2``).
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

from keyposes import Budget, Settings, extract, make_clip  # noqa: E402
from keyposes.contacts import clip_contacts  # noqa: E402
from keyposes.key_constraints import KeyConstraints  # noqa: E402

CLIP = REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh"
FIRST = 2  # Blender frame of the clip's first row


def _import(mode):
    return be.import_bvh(CLIP, mode)


@pytest.fixture()
def walk(blender_addon):
    return _import("QUATERNION")


def _reduce(obj, source, **options):
    obj.animation_data.action = source
    bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, **options)
    action = obj.animation_data.action
    assert action is not source
    return action, action["keyposes"].to_dict()


def _played_cm(obj, action, frames):
    """Every bone's head (cm, armature space) as Blender plays ``action`` at ``frames``."""
    obj.animation_data.action = action
    out = np.empty((len(frames), len(obj.pose.bones), 3))
    for i, f in enumerate(frames):
        bpy.context.scene.frame_set(int(f))
        out[i] = [tuple(pb.head) for pb in obj.pose.bones]
    return out * 100.0


def _library_spans(motion):
    """The library's contact spans on the file's clip, in Blender frames."""
    clip = make_clip(motion)
    found = clip_contacts(clip)
    return found, {
        name: [[a + clip.start + 1, b + clip.start + 1] for a, b in spans] for name, spans in found.spans().items()
    }


def _labels(spans, names, frames):
    out = np.zeros((len(frames), len(names)), dtype=bool)
    for j, name in enumerate(names):
        for a, b in spans.get(name, []):
            out[(frames >= a) & (frames <= b), j] = True
    return out


def test_contact_keys_and_spans_stored(walk):
    motion, obj, source = walk
    action, info = _reduce(obj, source, budget="ERROR", max_error_cm=2.0, method="optimal", contact_keys=True)
    stored = info["contacts"]
    found, spans = _library_spans(motion)
    assert set(stored["contacts"]) == set(found.names) and found.has_feet
    # Blender's heads (z up, metres) and the file's joints (y up, cm) are the same points: the
    # add-on's contacts are the library's on the file, frame for frame
    frames = np.arange(FIRST, int(round(source.frame_range[1])) + 1)
    mine = _labels(stored["contacts"], found.names, frames)
    theirs = _labels(spans, found.names, frames)
    assert mine.any() and (mine == theirs).mean() >= 0.99
    assert stored["floor_cm"] == pytest.approx(found.floor_cm, abs=0.01)
    events = {f for spans_ in stored["contacts"].values() for span in spans_ for f in span}
    assert events and events <= set(info["frames"])  # every onset and release is a key
    assert set(info["forced_frames"]) == events | {int(frames[0]), int(frames[-1])}
    assert info["played_error_cm"] <= 2.0
    plain, _ = _reduce(obj, source, budget="ERROR", max_error_cm=2.0, method="optimal")
    assert plain["keyposes"]["n_keys"] <= info["n_keys"]
    assert "contacts" not in plain["keyposes"]  # no contacts asked for: none looked for


@pytest.mark.parametrize("method", ["optimal", "greedy", "uniform", "exact"])
def test_forced_frames_and_spacing_in_every_method(walk, method):
    _, obj, source = walk
    action, info = _reduce(
        obj, source, budget="ERROR", max_error_cm=2.0, method=method, force_frames="40, 200", min_spacing=4
    )
    keys = np.array(info["frames"])
    assert {40, 200} <= set(keys.tolist())
    assert np.diff(keys).min() >= 4
    assert info["played_error_cm"] <= 2.0 and info["min_spacing"] == 4
    frames = np.arange(FIRST, int(round(source.frame_range[1])) + 1)
    original = _played_cm(obj, source, frames)
    played = _played_cm(obj, action, frames)
    assert np.linalg.norm(played - original, axis=-1).max() <= 2.0 + 1e-6


def test_count_with_forced_frames(walk):
    _, obj, source = walk
    _, info = _reduce(obj, source, budget="COUNT", n_keys=12, method="optimal", force_frames="100")
    assert info["n_keys"] == 12 and 100 in info["frames"]
    n_actions = len(bpy.data.actions)
    obj.animation_data.action = source
    with pytest.raises(RuntimeError, match=r"3 keys cannot hold the 4 forced keys"):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, budget="COUNT", n_keys=3, force_frames="40,100")
    with pytest.raises(RuntimeError, match=r"forced keys 40 and 42 are closer than the least spacing of 5"):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, force_frames="40,42", min_spacing=5)
    with pytest.raises(RuntimeError, match=r"forced frame 9999 is outside the frames reduced"):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, force_frames="9999")
    with pytest.raises(RuntimeError, match=r"whole frame numbers separated by commas, got 'x'"):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, force_frames="12,x")
    with pytest.raises(RuntimeError, match=r"the foot drift goes with an error budget \(cm\), not a key count"):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, budget="COUNT", n_keys=20, foot_drift_cm=0.5)
    assert obj.animation_data.action == source and len(bpy.data.actions) == n_actions


@pytest.mark.parametrize("mode", ["QUATERNION", "NATIVE"])
def test_foot_drift_exact_as_blender_plays(blender_addon, mode):
    """``exact`` with a 0.5 cm foot drift: every contact frame of every foot bone within 0.5 cm
    as Blender plays it, every bone within 2 cm; on the quaternion import the count the
    library's own optimum of the same per-frame budgets finds (Blender plays nlerp, the
    library's ``--rebuild nlerp``); on the Euler import (Euler blends, which the library's
    rebuild does not model) the segments over either budget repaired, keys 3 frames apart."""
    motion, obj, source = _import(mode)
    spacing = 1 if mode == "QUATERNION" else 3
    action, info = _reduce(
        obj, source, budget="ERROR", max_error_cm=2.0, method="exact", foot_drift_cm=0.5, min_spacing=spacing
    )
    assert np.diff(info["frames"]).min() >= spacing
    frames = np.arange(FIRST, int(round(source.frame_range[1])) + 1)
    original = _played_cm(obj, source, frames)
    played = _played_cm(obj, action, frames)
    d = np.linalg.norm(played - original, axis=-1)
    assert d.max() <= 2.0 + 1e-6
    names = [pb.name for pb in obj.pose.bones]
    planted = _labels(info["contacts"]["contacts"], names, frames)
    assert planted.sum() > 50
    assert d[planted].max() <= 0.5 + 1e-6
    assert info["played_foot_drift_cm"] == pytest.approx(d[planted].max(), abs=1e-4)
    _, plain = _reduce(obj, source, budget="ERROR", max_error_cm=2.0, method="exact", min_spacing=spacing)
    assert plain["n_keys"] < info["n_keys"]  # the plain optimum lets a planted foot slide further
    if mode != "QUATERNION":
        return
    lib = extract(
        motion,
        Settings(
            method="optimal",
            budget=Budget(max_error=2.0, measure="position_max_cm"),
            rebuild="nlerp",
            constraints=KeyConstraints(foot_drift=0.5),
        ),
    )
    assert abs(lib.result.n_keys - info["n_keys"]) <= 1


def test_contacts_without_the_library_say_how_to_install_it(walk, monkeypatch):
    _, obj, source = walk
    monkeypatch.setitem(sys.modules, "keyposes", None)  # as if keyposes were not installed
    obj.animation_data.action = source
    with pytest.raises(
        RuntimeError,
        match=r"the contact options \(.*\) needs the keyposes library in Blender's "
        r"Python: .* -m pip install keyposes",
    ):
        bpy.ops.keyposes.reduce_to_key_poses(frame_start=FIRST, contact_keys=True)
    assert obj.animation_data.action == source
    # forced frames and the spacing need NumPy alone
    _, info = _reduce(
        obj, source, budget="ERROR", max_error_cm=2.0, method="optimal", force_frames="100", min_spacing=2
    )
    assert 100 in info["frames"]


def test_foot_drift_bezier_as_blender_plays(walk):
    """Bezier keys with the foot drift: the library's cubic optimum under the same per-frame
    budgets among the candidates, every planted foot bone within 0.5 cm as Blender plays the
    handles, with fewer keys than linear keys need."""
    _, obj, source = walk
    action, info = _reduce(
        obj, source, budget="ERROR", max_error_cm=2.0, method="exact", foot_drift_cm=0.5, interpolation="BEZIER"
    )
    frames = np.arange(FIRST, int(round(source.frame_range[1])) + 1)
    d = np.linalg.norm(_played_cm(obj, action, frames) - _played_cm(obj, source, frames), axis=-1)
    names = [pb.name for pb in obj.pose.bones]
    planted = _labels(info["contacts"]["contacts"], names, frames)
    assert d.max() <= 2.0 + 1e-6 and d[planted].max() <= 0.5 + 1e-6
    _, linear = _reduce(obj, source, budget="ERROR", max_error_cm=2.0, method="exact", foot_drift_cm=0.5)
    assert info["n_keys"] < linear["n_keys"]


def test_apex_keys_on_a_run(blender_addon, shared_data):
    """CMU 09_01 (a run: flights with both feet off the floor): the jump apexes the add-on finds
    are the library's on the file, and each is a key."""
    path = shared_data / "cmu" / "09_01.bvh"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    motion, obj, source = be.import_bvh(path, "QUATERNION")
    _, info = _reduce(obj, source, budget="ERROR", max_error_cm=2.0, method="optimal", apex_keys=True)
    clip = make_clip(motion)
    apexes = [int(a) + clip.start + 1 for a in clip_contacts(clip).apexes]
    assert apexes and info["contacts"]["apexes"] == apexes
    assert set(apexes) <= set(info["frames"]) and info["played_error_cm"] <= 2.0
