"""What Blender plays from keyposes' glTF and USD exports, on every BVH in ../shared/data.

Run in the Blender venv (``bpy`` installed; see ``.ci/run``)::

    PYTHONPATH=src .venv-blender/bin/python benchmarks/export_blender.py [DATA_DIR]

Writes ``benchmarks/results/export_blender.txt``. For each clip, keys every 0.1 s and the
``optimal`` keys at 4 % of the frames; the file is imported into a fresh scene (rate set from
the file first), each F-curve's keyframe count is compared with the key count, and the bones'
world heads are read at every frame of the span. Columns, all the largest over joints and
frames, in cm:

* ``vs nlerp``: Blender's pose against the normalised linear blend of the exported key
  quaternions (what Blender's linear quaternion F-curves compute);
* ``vs keyposes``: against keyposes' slerp rebuild (``reconstruct(..., mode="slerp")``), the
  error keyposes reports being measured against the latter;
* ``at keys``: the same at the key frames only.
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT = REPO.parent / "shared" / "data"
sys.path.insert(0, str(REPO / "tools"))


def main(argv=None) -> int:
    import blender_eval as be
    import bpy

    import keyposes
    from keyposes.exporters import export
    from keyposes.exporters._pose import key_poses, segments
    from keyposes.features import make_clip
    from keyposes.kinematics import joint_positions
    from keyposes.reconstruction import reconstruct
    from keyposes.rotations import quat_normalize
    from keyposes.selection import n_keys_for_rate
    from keyposes.selection.optimal.channels import optimal_path

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    files = sorted(data.rglob("*.bvh"))
    out_dir = Path("/tmp") / "keyposes-export-blender"
    out_dir.mkdir(exist_ok=True)
    lines = [
        f"Blender {bpy.app.version_string} (bpy wheel) playing keyposes exports; {platform.machine()}",
        "cm, largest over joints and frames; keys/curve: keyframes per F-curve == keys (every curve)",
        "",
        "clip                                   keys          format  keys/curve  vs nlerp  vs keyposes  at keys",
        "-" * 104,
    ]
    t0 = time.perf_counter()
    for f in files:
        motion = keyposes.read(f)
        clip = make_clip(motion)
        step = max(2, int(round(motion.fps / 10)))
        dense = np.unique(np.r_[clip.start : motion.n_frames - 1 : step, motion.n_frames - 1])
        k4 = n_keys_for_rate(0.04, clip.n_frames)
        sparse = optimal_path(clip.channels, max_keys=k4).keys(k4) + clip.start
        for label, keys in ((f"0.1 s ({len(dense)})", dense), (f"optimal 4% ({len(sparse)})", sparse)):
            span = motion.frames(int(keys[0]), int(keys[-1]) + 1)
            rows = keys - keys[0]
            slerp_cm = joint_positions(span, reconstruct(span, rows, mode="slerp").values) * motion.cm_per_unit
            kp = key_poses(motion, keys)
            seg, a = segments(kp.key_rows, kp.n_span)
            q = quat_normalize((1 - a)[:, None, None] * kp.rotations[seg] + a[:, None, None] * kp.rotations[seg + 1])
            t = (1 - a)[:, None, None] * kp.translations[seg] + a[:, None, None] * kp.translations[seg + 1]
            nlerp_cm = kp.positions_cm(q, t)
            formats = [".glb", ".usdc"] if label.startswith("0.1") else [".glb"]
            for suffix in formats:
                path = out_dir / f"{f.stem}{suffix}"
                export(motion, keys, path)
                if suffix == ".glb":
                    scene = be.import_gltf(path)
                    frames = np.arange(rows[-1] + 1) * motion.frame_time * scene.render.fps
                else:
                    scene = be.import_usd(path, motion.fps)
                    frames = np.arange(rows[-1] + 1, dtype=float)
                obj = be.armature(scene)
                counts = {len(fc.keyframe_points) for fc in be.action_fcurves(obj.animation_data.action)}
                played = be.world_heads_yup_cm(obj, motion.skeleton.names, frames)
                d_n = np.linalg.norm(played - nlerp_cm, axis=-1)
                d_s = np.linalg.norm(played - slerp_cm, axis=-1)
                ok = "yes" if counts == {len(keys)} else f"NO {sorted(counts)}"
                lines.append(
                    f"{f.name[:38]:38s} {label:17s} {suffix:6s} {ok:>10s}  {d_n.max():8.4f}  "
                    f"{d_s.max():11.3f}  {d_s[rows].max():7.4f}"
                )
    lines.append("-" * 104)
    lines.append(f"({time.perf_counter() - t0:.0f} s)")
    text = "\n".join(lines) + "\n"
    (HERE / "results" / "export_blender.txt").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
