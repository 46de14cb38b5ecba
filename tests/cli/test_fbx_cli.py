"""keyposes info / extract / export / convert on the FBX test files (needs the extra fbx)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from keyposes.io import fbx, read
from keyposes.kinematics import joint_positions

DATA = REPO / "tests" / "data" / "fbx"
FILES = sorted(DATA.glob("*.fbx"))
pytestmark = pytest.mark.skipif(not fbx.engine_available(), reason="the extra fbx (pufbx) is not installed")


def keyposes(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "keyposes", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_info_lists_every_file_of_a_folder_with_its_takes():
    out = keyposes("info", DATA, "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["path"].rsplit("/", 1)[-1]: r for r in json.loads(out.stdout)}
    assert sorted(rows) == [f.name for f in FILES]
    max7 = rows["ufbx_max7_skin_5000_binary.fbx"]["meta"]
    assert [(t["name"], t["frames"]) for t in max7["takes"]] == [("Take 001", 21), ("(internal)", 1)]
    line = keyposes("info", DATA / "ufbx_max7_skin_5000_binary.fbx").stdout
    assert "take 'Take 001' (takes: 'Take 001' (21 frames), '(internal)' (1 frame)); FBX 5.0 binary" in line


def test_take_option_and_its_error():
    path = DATA / "ufbx_max7_skin_5000_binary.fbx"
    assert keyposes("info", path, "--take", "(internal)").stdout.split(", ")[1] == "1 frames at 30 fps (0.03 s)"
    bad = keyposes("info", path, "--take", "nope")
    assert bad.returncode == 1
    assert bad.stderr.strip() == (
        f"keyposes: error: {path}: no take named 'nope'; the file's takes: 'Take 001', '(internal)'"
    )


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_extract_export_and_convert(path, tmp_path):
    ex = keyposes("extract", path, "--method", "greedy", "--keys", "5", "--quiet", "--out", tmp_path)
    assert ex.returncode == 0, ex.stderr
    keys = json.loads((tmp_path / f"{path.stem}.keys.json").read_text())
    assert len(keys["keys"]) == 5
    glb = tmp_path / f"{path.stem}.glb"
    out = keyposes("export", path, "--method", "greedy", "--keys", "5", "-o", glb)
    assert out.returncode == 0, out.stderr
    assert glb.stat().st_size > 0
    bvh = tmp_path / f"{path.stem}.bvh"
    conv = keyposes("convert", path, "-o", bvh)
    assert conv.returncode == 0, conv.stderr
    # the BVH written from an FBX gives back the FBX's joint positions (in file units: a BVH states no
    # unit, so its reader guesses one from the figure's size)
    a, b = read(path), read(bvh)
    d = np.linalg.norm(joint_positions(a) - joint_positions(b), axis=-1)
    assert d.max() < 1e-6


def test_batch_reads_an_fbx_folder(tmp_path):
    out = keyposes("batch", DATA, "--out", tmp_path / "run", "--method", "uniform", "--keys", "5", "--jobs", "2")
    assert out.returncode == 0, out.stderr
    assert f"complete: {len(FILES)} of {len(FILES)} clips done" in out.stderr + out.stdout
    records = [json.loads(line) for line in (tmp_path / "run" / "records.jsonl").read_text().splitlines()]
    assert sorted(r["source"].rsplit("/", 1)[-1] for r in records if r.get("status") == "ok") == [f.name for f in FILES]
