"""The Blender extension, installed from the zip the build script makes, run headless on a CMU clip.

Runs where ``bpy`` is installed (the Blender venv of ``.ci/run``). The add-on's keys and
errors are checked against keyposes' own: the same clip read by keyposes, the same method on
the same features (joint positions), the same budget.
"""

from __future__ import annotations

import sys

import pytest
from conftest import REPO

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_eval as be  # noqa: E402

from keyposes import Budget, Settings, extract, inputs_for, make_clip, select  # noqa: E402
from keyposes.evaluation import error_of_keys  # noqa: E402
from keyposes.selection.fewest import fewest_keys  # noqa: E402

CLIP = REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh"


@pytest.fixture()
def addon(blender_addon):
    """The extension, installed once per session (``tests/conftest.py``)."""
    return blender_addon


@pytest.fixture()
def armature(addon):
    """CMU 02_01 imported in metres (BVH units times keyposes' detected unit), quaternion rotations."""
    return be.import_bvh(CLIP, "QUATERNION")


def _run(obj, source, **options):
    obj.animation_data.action = source
    # BVH frame 0 (the T-pose, left out by keyposes) is Blender frame 1: start at frame 2
    bpy.ops.keyposes.reduce_to_key_poses(frame_start=2, **options)
    action = obj.animation_data.action
    assert action is not source and action.name.startswith(source.name)
    return action, dict(action["keyposes"])


def _keyframes_per_curve(action):
    return {len(fc.keyframe_points) for fc in be.action_fcurves(action)}


def test_error_budget_matches_keyposes_optimal(armature):
    motion, obj, source = armature
    action, info = _run(obj, source, budget="ERROR", max_error_cm=2.0, method="optimal")
    # The add-on's optimal (NumPy only) is the channel-space optimum on the joint positions, the
    # count searched for the budget as the library's count search does, the error being what
    # Blender plays (nlerp of the quaternion curves), so its keys are the library's keys for
    # the count it finds.
    ex = extract(motion, Settings(method="optimal", features="positions", budget=Budget(n_keys=info["n_keys"])))
    file_keys = [f - 1 for f in info["frames"]]  # Blender frame f is BVH frame f - 1
    assert file_keys == list(ex.result.keys)
    assert info["played_error_cm"] <= 2.0
    assert info["error_cm"] == pytest.approx(info["played_error_cm"], abs=0.001)  # the model is what Blender plays
    assert _keyframes_per_curve(action) == {info["n_keys"]}
    assert len(be.action_fcurves(action)) == len(be.action_fcurves(source))
    # the library's count search on its slerp rebuild finds nearly the same count
    clip = make_clip(motion)
    x = inputs_for(clip, "optimal", features="positions")
    rows = fewest_keys(
        lambda n: select(x, "optimal", Budget(n_keys=n)),
        error_of_keys(clip, "position_max_cm"),
        2.0,
        n_max=clip.n_frames,
    )
    assert abs(len(rows) - info["n_keys"]) <= 3
    exact = extract(motion, Settings(method="optimal", budget=Budget(max_error=2.0, measure="position_max_cm")))
    assert exact.result.n_keys <= info["n_keys"]


def test_key_count_matches_keyposes_greedy_and_bezier(armature):
    motion, obj, source = armature
    action, info = _run(obj, source, budget="COUNT", n_keys=20, method="greedy", interpolation="BEZIER")
    ex = extract(motion, Settings(method="greedy", features="positions", budget=Budget(n_keys=20)))
    assert [f - 1 for f in info["frames"]] == list(ex.result.keys)
    # Bezier with fitted tangents plays closer than keyposes' linear rebuild of the same keys
    assert info["played_error_cm"] < ex.result.errors.position_max_cm
    assert info["error_cm"] == pytest.approx(info["played_error_cm"], abs=0.001)
    assert _keyframes_per_curve(action) == {20}
    points = [k for fc in be.action_fcurves(action) for k in fc.keyframe_points]
    assert {k.interpolation for k in points} == {"BEZIER"} and {k.handle_left_type for k in points} == {"FREE"}


def test_left_out_joints_and_bad_names(armature):
    motion, obj, source = armature
    _, all_joints = _run(obj, source, budget="COUNT", n_keys=12, method="uniform")
    hands = "LeftHand,RightHand,LThumb,RThumb,LeftFingerBase,RightFingerBase,LeftHandIndex1,RightHandIndex1"
    _, no_hands = _run(obj, source, budget="COUNT", n_keys=12, method="uniform", exclude=hands)
    assert list(no_hands["frames"]) == list(all_joints["frames"])  # uniform ignores the poses
    assert no_hands["played_error_cm"] <= all_joints["played_error_cm"]
    obj.animation_data.action = source
    with pytest.raises(RuntimeError, match="no bone named Tail"):
        bpy.ops.keyposes.reduce_to_key_poses(exclude="Tail")
