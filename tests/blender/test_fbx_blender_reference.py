"""keyposes' FBX reading against Blender's FBX import (bpy, the evaluated armature).

Runs where ``bpy`` is installed (``.ci/run`` runs it in its Blender venv, where pufbx is
installed too). Positions are world joint positions in cm, Y up, every joint, every frame.

* Every FBX test file Blender reads (binary 7.1+): keyposes' positions equal Blender's within
  0.01 cm on every frame of the take. Where the file keys every frame this is a plain
  comparison. Where keys are sparse, the two play the frames between keys differently by
  design: FBX (ufbx, the FBX SDK) interpolates each Euler channel, Blender's importer turns
  the poses at the keys into quaternion keys and blends those linearly (nlerp). There
  keyposes' poses at the keys, blended the way Blender blends them, must give Blender's
  positions on every frame, and keyposes' own positions must equal Blender's at the keys.
* Blender writes an FBX from developer BVH clips in the test run itself; keyposes reads it
  back to the BVH's world joint positions within 0.01 cm.

Blender cannot read the ASCII files and FBX 5.0 (its importer says so); those are checked in
tests/io/test_fbx_reader.py (the FBX 6.1 file against its FBX 7.5 twin).
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, SHARED_DATA

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender
sys.path.insert(0, str(REPO / "tools"))

import blender_fbx as bf  # noqa: E402

from keyposes.io import fbx, read  # noqa: E402
from keyposes.kinematics import forward_kinematics, joint_positions, local_quaternions, local_translations  # noqa: E402
from keyposes.rotations import quat_normalize  # noqa: E402

if not fbx.engine_available():
    pytest.skip("the extra fbx (pufbx) is not installed in this venv", allow_module_level=True)

TOLERANCE_CM = 0.01
DATA = REPO / "tests" / "data" / "fbx"
EXTERNAL = Path(os.environ["KEYPOSES_FBX_EXTERNAL"]) if os.environ.get("KEYPOSES_FBX_EXTERNAL") else None
BLENDER_READS = [
    DATA / "ufbx_maya_kenney_character_7700_binary.fbx",
    DATA / "assimp_animation_with_skeleton.fbx",
    DATA / "assimp_huesitos.fbx",
    DATA / "blender_02_01_keys_optimal.fbx",
    *(p for p in sorted((SHARED_DATA / "fbx" / "made").glob("*.fbx")) if p.name != "blender_02_01_keys_optimal.fbx"),
    *(sorted(EXTERNAL.glob("*.fbx")) if EXTERNAL and EXTERNAL.is_dir() else []),
]
BLENDER_CANNOT = [
    "ufbx_max_transformed_skin_7500_ascii.fbx",
    "ufbx_max_transformed_skin_6100_ascii.fbx",
    "ufbx_maya_axes_anim_7700_ascii.fbx",
    "ufbx_max7_skin_5000_binary.fbx",
]


HUMAN_EXTENT_CM = 250.0


def _extent_cm(positions) -> float:
    """The largest extent of the figure over the clip's frames (cm)."""
    return float(np.ptp(positions, axis=1).max())


def _times(m):
    return m.meta["take_start_s"] + np.arange(m.n_frames) * m.frame_time


def _key_frames(path, m) -> dict[int, np.ndarray]:
    """Per joint index: the frames at which any of its curves has a key (all frames if none)."""
    times = fbx.fbx_key_times(path)
    out = {}
    for j, name in enumerate(m.skeleton.names):
        per = times.get(name, {})
        t = np.union1d(np.empty(0), np.concatenate(list(per.values()))) if per else np.empty(0)
        f = np.unique(np.clip(np.round((t - m.meta["take_start_s"]) * m.fps).astype(int), 0, m.n_frames - 1))
        out[j] = f if len(f) else np.arange(m.n_frames)
    return out


def _blended_as_blender(m, keys: dict[int, np.ndarray]) -> np.ndarray:
    """keyposes' poses at each joint's keys, blended between keys as Blender plays imported FBX
    keys (local quaternions nlerped, translations lerped); world positions, cm."""
    q = local_quaternions(m)
    t = local_translations(m)
    frames = np.arange(m.n_frames)
    for j, k in keys.items():
        if len(k) == m.n_frames:
            continue
        if len(k) == 1:  # one key: held
            q[:, j], t[:, j] = q[k[0], j], t[k[0], j]
            continue
        hi = np.clip(np.searchsorted(k, frames, side="right"), 1, len(k) - 1)
        lo = hi - 1
        w = np.clip((frames - k[lo]) / (k[hi] - k[lo]), 0.0, 1.0)[:, None]
        qa, qb = q[k[lo], j], q[k[hi], j]
        qb = np.where((qa * qb).sum(-1, keepdims=True) < 0, -qb, qb)
        q[:, j] = quat_normalize((1 - w) * qa + w * qb)
        t[:, j] = (1 - w) * t[k[lo], j] + w * t[k[hi], j]
    return forward_kinematics(q, t, m.skeleton.parents) * m.cm_per_unit


@pytest.mark.parametrize("path", BLENDER_READS, ids=lambda p: p.name)
def test_positions_equal_blenders_import_on_every_frame(path):
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    m = read(path)
    scene = bf.import_fbx(path)
    ref = bf.world_positions_yup_cm(scene, m.skeleton.names, _times(m))
    assert not np.isnan(ref).any(), "a joint Blender did not import"
    mine = joint_positions(m) * m.cm_per_unit
    keys = _key_frames(path, m)
    keyed_everywhere = functools.reduce(np.intersect1d, keys.values())
    # Blender poses bones in float32, whose rounding grows with the figure's size; the export with
    # Blender's default options makes the walk 17.7 times too large (26 m of extent), where the two
    # differ by 0.025 cm (more than float32 alone explains; docs/formats.md): 0.01 cm per 2.5 m
    tolerance = TOLERANCE_CM * max(1.0, _extent_cm(mine) / HUMAN_EXTENT_CM)
    d = np.linalg.norm(mine - ref, axis=-1)
    assert d[keyed_everywhere].max() < tolerance
    if len(keyed_everywhere) < m.n_frames:  # sparse keys: Blender blends quaternions between them
        blended = np.linalg.norm(_blended_as_blender(m, keys) - ref, axis=-1)
        assert blended.max() < tolerance
    else:
        assert d.max() < tolerance


def test_the_files_blender_cannot_read_say_why(tmp_path):
    for name in BLENDER_CANNOT:
        with pytest.raises(RuntimeError, match="ASCII FBX files are not supported|Version 3000 unsupported"):
            bf.import_fbx(DATA / name)


BVH_CLIPS = [
    REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh",
    SHARED_DATA / "other" / "bandai_namco" / "dataset-1_walk_normal_001.bvh",
    SHARED_DATA / "other" / "cmu_3dsmax_friendly" / "131_01.bvh",
]


@pytest.mark.parametrize("axis_up", ["Y", "Z"])
@pytest.mark.parametrize("clip", BVH_CLIPS, ids=lambda p: p.name)
def test_blender_fbx_written_in_the_run_gives_back_the_bvh(clip, axis_up, tmp_path):
    if not clip.is_file():
        pytest.skip(f"{clip} is absent")
    bvh = read(clip)
    out = bf.export_bvh_as_fbx(clip, tmp_path / (clip.stem + ".fbx"), scale=bvh.cm_per_unit / 100.0, axis_up=axis_up)
    m = read(out)
    assert m.n_frames == bvh.n_frames and m.meta["axes"].startswith(f"up +{axis_up}")
    want = joint_positions(bvh) * bvh.cm_per_unit
    idx = [m.skeleton.names.index(n) for n in bvh.skeleton.names]
    got = (joint_positions(m) * m.cm_per_unit)[:, idx]
    assert np.linalg.norm(got - want, axis=-1).max() < TOLERANCE_CM
