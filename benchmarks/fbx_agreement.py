"""The agreement figures of the FBX reader (docs/formats.md, FBX), measured as the tests measure them.

Run in the Blender venv: ``PYTHONPATH=src /work/venv-blender/bin/python benchmarks/fbx_agreement.py
--out benchmarks/results/fbx_agreement.txt`` (with ``KEYPOSES_FBX_EXTERNAL`` set, the Mixamo
clips too). World joint positions in cm, Y up, every joint; "max" is the largest distance
between the two readings of one joint in one frame:

* against Blender's FBX import (``tests/blender/test_fbx_blender_reference.py``): on every
  frame, and for sparse keys also keyposes' poses at the keys blended as Blender blends them;
* against the BVH a Blender-written FBX came from (written here, as in the test);
* the FBX 6.1 file against its FBX 7.5 twin.
"""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "tools"), str(REPO / "tests"), str(REPO / "tests" / "blender")]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)

    import blender_fbx as bf
    import test_fbx_blender_reference as ref_test

    from keyposes.io import read
    from keyposes.kinematics import joint_positions

    lines = [
        "# keyposes FBX reader against Blender's import (bpy), against the source BVH, and 6.1 vs 7.5",
        "",
        "| file | joints x frames | frames keyed on every joint | max vs Blender, all frames (cm) "
        "| max at the keys (cm) | max vs Blender's blend of keyposes' key poses (cm) |",
        "|---|---|---|---|---|---|",
    ]
    for path in ref_test.BLENDER_READS:
        if not path.is_file():
            continue
        m = read(path)
        scene = bf.import_fbx(path)
        blender = bf.world_positions_yup_cm(scene, m.skeleton.names, ref_test._times(m))
        mine = joint_positions(m) * m.cm_per_unit
        keys = ref_test._key_frames(path, m)
        everywhere = functools.reduce(np.intersect1d, keys.values())
        d = np.linalg.norm(mine - blender, axis=-1)
        blended = (
            f"{np.linalg.norm(ref_test._blended_as_blender(m, keys) - blender, axis=-1).max():.2g}"
            if len(everywhere) < m.n_frames
            else "(every frame keyed)"
        )
        lines.append(
            f"| {path.name} | {m.skeleton.n_joints} x {m.n_frames} | {len(everywhere)} | {d.max():.2g} | "
            f"{d[everywhere].max():.2g} | {blended} |"
        )
    lines += [
        "",
        "| BVH clip written as FBX by Blender in this run | up | frames | max vs the BVH (cm) |",
        "|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for clip in ref_test.BVH_CLIPS:
            if not clip.is_file():
                continue
            bvh = read(clip)
            want = joint_positions(bvh) * bvh.cm_per_unit
            for up in ("Y", "Z"):
                out = bf.export_bvh_as_fbx(
                    clip, Path(tmp) / f"{clip.stem}_{up}.fbx", scale=bvh.cm_per_unit / 100, axis_up=up
                )
                m = read(out)
                idx = [m.skeleton.names.index(n) for n in bvh.skeleton.names]
                got = (joint_positions(m) * m.cm_per_unit)[:, idx]
                worst = np.linalg.norm(got - want, axis=-1).max()
                lines.append(f"| {clip.name} | {up} | {m.n_frames} | {worst:.2g} |")
    data = REPO / "tests" / "data" / "fbx"
    a = read(data / "ufbx_max_transformed_skin_6100_ascii.fbx")
    b = read(data / "ufbx_max_transformed_skin_7500_ascii.fbx")
    lines += [
        "",
        f"FBX 6.1 ASCII vs its FBX 7.5 ASCII twin (3ds Max, 5 bones x 101 frames): max "
        f"{np.linalg.norm(joint_positions(a) - joint_positions(b), axis=-1).max():.2g} cm",
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
