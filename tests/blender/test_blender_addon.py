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
import build_blender_addon  # noqa: E402

import keyposes  # noqa: E402
from keyposes import Budget, Settings, extract, inputs_for, make_clip, select  # noqa: E402
from keyposes.evaluation import error_of_keys  # noqa: E402
from keyposes.selection.fewest import fewest_keys  # noqa: E402

CLIP = REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh"


@pytest.fixture(scope="module")
def addon(tmp_path_factory):
    """The extension installed into a throw-away repository, removed afterwards."""
    zip_path = build_blender_addon.build(tmp_path_factory.mktemp("dist") / "keyposes_reduce.zip")
    repo_dir = tmp_path_factory.mktemp("extensions")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.preferences.extension_repo_add(name="keyposes_test", type="LOCAL", custom_directory=str(repo_dir),
                                           use_custom_directory=True)
    repos = bpy.context.preferences.extensions.repos
    module = next(r.module for r in repos if r.name == "keyposes_test")
    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo=module, enable_on_install=True)
    assert hasattr(bpy.ops.keyposes, "reduce_to_key_poses")
    yield module
    index = next(i for i, r in enumerate(bpy.context.preferences.extensions.repos) if r.name == "keyposes_test")
    bpy.ops.preferences.extension_repo_remove(index=index, remove_files=True)


@pytest.fixture()
def armature(addon):
    """CMU 02_01 imported in metres (BVH units times keyposes' detected unit), quaternion rotations."""
    motion = keyposes.read(CLIP)
    bpy.ops.wm.read_homefile(use_empty=True)  # a new scene; the preferences (and the add-on) stay
    bpy.ops.import_anim.bvh(filepath=str(CLIP), global_scale=motion.cm_per_unit / 100.0, rotate_mode="QUATERNION",
                            update_scene_fps=True, update_scene_duration=True)
    obj = bpy.context.active_object
    return motion, obj, obj.animation_data.action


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
    # The add-on's optimal (NumPy only, no numba in Blender) is the channel-space optimum on the
    # joint positions with the count searched for the budget, as the library's count search
    # gives it; the library's exact cm optimum (numba) needs no more keys than that.
    clip = make_clip(motion)
    x = inputs_for(clip, "optimal", features="positions")
    rows = fewest_keys(lambda n: select(x, "optimal", Budget(n_keys=n)), error_of_keys(clip, "position_max_cm"),
                       2.0, n_max=clip.n_frames)
    exact = extract(motion, Settings(method="optimal", budget=Budget(max_error=2.0, measure="position_max_cm")))
    assert exact.result.n_keys <= len(rows)
    ex = extract(motion, Settings(method="optimal", features="positions", budget=Budget(n_keys=len(rows))))
    assert list(ex.key_rows) == list(rows)
    file_keys = [f - 1 for f in info["frames"]]  # Blender frame f is BVH frame f - 1
    assert file_keys == list(ex.result.keys)
    assert info["error_cm"] == pytest.approx(ex.result.errors.position_max_cm, abs=0.01)
    assert info["error_cm"] <= 2.0
    assert _keyframes_per_curve(action) == {info["n_keys"]}
    assert len(be.action_fcurves(action)) == len(be.action_fcurves(source))
    # quaternion curves keyed linearly play as nlerp: close to, not equal to, the slerp figure
    assert info["played_error_cm"] == pytest.approx(info["error_cm"], abs=0.1)


def test_key_count_matches_keyposes_greedy_and_bezier(armature):
    motion, obj, source = armature
    action, info = _run(obj, source, budget="COUNT", n_keys=20, method="greedy", interpolation="BEZIER")
    ex = extract(motion, Settings(method="greedy", features="positions", budget=Budget(n_keys=20)))
    assert [f - 1 for f in info["frames"]] == list(ex.result.keys)
    assert info["error_cm"] == pytest.approx(ex.result.errors.position_max_cm, abs=0.01)
    assert _keyframes_per_curve(action) == {20}
    assert {k.interpolation for fc in be.action_fcurves(action) for k in fc.keyframe_points} == {"BEZIER"}


def test_left_out_joints_and_bad_names(armature):
    motion, obj, source = armature
    _, all_joints = _run(obj, source, budget="COUNT", n_keys=12, method="uniform")
    hands = "LeftHand,RightHand,LThumb,RThumb,LeftFingerBase,RightFingerBase,LeftHandIndex1,RightHandIndex1"
    _, no_hands = _run(obj, source, budget="COUNT", n_keys=12, method="uniform", exclude=hands)
    assert list(no_hands["frames"]) == list(all_joints["frames"])  # uniform ignores the poses
    assert no_hands["error_cm"] <= all_joints["error_cm"]
    obj.animation_data.action = source
    with pytest.raises(RuntimeError, match="no bone named Tail"):
        bpy.ops.keyposes.reduce_to_key_poses(exclude="Tail")
