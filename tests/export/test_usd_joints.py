"""USD writes the file's joints only, unless the End Site leaf joints are asked for."""

from __future__ import annotations

import numpy as np
import pytest

import keyposes
from keyposes.exporters import export


@pytest.mark.parametrize("end_joints", [False, True])
def test_usd_joints_and_attributes(sample_bvh, tmp_path, end_joints):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdSkel

    motion = keyposes.read(sample_bvh)
    keys = np.array([1, 60, 200, 343])
    out = tmp_path / "walk.usda"
    export(motion, keys, out, usd_end_joints=end_joints)
    stage = Usd.Stage.Open(str(out))
    skel = UsdSkel.Skeleton(stage.GetDefaultPrim().GetChild("Skeleton"))
    anim = UsdSkel.Animation(skel.GetPrim().GetChild("Animation"))
    joints = list(skel.GetJointsAttr().Get())
    n, n_end = motion.skeleton.n_joints, len(motion.skeleton.end_sites)
    assert len(joints) == n + (n_end if end_joints else 0)
    assert any(j.endswith("_end") for j in joints) == end_joints
    assert len(anim.GetJointsAttr().Get()) == n
    # rotations and translations are sampled at the keys; scales are one constant value
    assert anim.GetRotationsAttr().GetNumTimeSamples() == len(keys)
    assert anim.GetScalesAttr().GetNumTimeSamples() == 0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(motion.fps)
    assert stage.GetFramesPerSecond() == pytest.approx(motion.fps)


def test_cli_usd_end_joints(sample_bvh, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdSkel

    from keyposes.cli import main

    joints = {}
    for flag in ([], ["--usd-end-joints"]):
        out = tmp_path / f"walk{len(flag)}.usda"
        assert main(["export", str(sample_bvh), "-o", str(out), "--method", "uniform", "--keys", "4", *flag]) == 0
        stage = Usd.Stage.Open(str(out))
        skel = UsdSkel.Skeleton(stage.GetDefaultPrim().GetChild("Skeleton"))
        joints[bool(flag)] = list(skel.GetJointsAttr().Get())
    assert not any(j.endswith("_end") for j in joints[False])
    assert len(joints[True]) > len(joints[False]) and joints[True][: len(joints[False])] == joints[False]
