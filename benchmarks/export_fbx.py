"""What a centimetre budget means in keyposes' FBX export, on every BVH in ../shared/data.

Run in the Blender venv (``bpy``, and ``pufbx`` for ufbx; see ``.ci/run``)::

    PYTHONPATH=src .venv-blender/bin/python benchmarks/export_fbx.py [DATA_DIR]

Writes ``benchmarks/results/export_fbx.txt``. For each clip and budget E (2 and 5 cm), the
keys are keyposes' exact optimum for E (``--method optimal --max-error E``: the fewest keys
whose slerp rebuild keeps every joint within E cm), exported to FBX; then, largest over joints
and frames of the span, in cm:

* ``slerp``: keyposes' slerp rebuild against the original (<= E by construction);
* ``FBX``: what the FBX plays (each Euler curve interpolated linearly: keyposes' channel
  rebuild) against the original;
* ``FBX-slerp``: the distance between the two;
* ``ufbx``: ufbx's playback of the file against keyposes' channel rebuild (the check that
  ``FBX`` is what the file plays; float32 in the file);
* ``Blender``: Blender's FBX import, played at every frame, against the original (Blender
  turns the Euler curves into quaternion curves keyed at the keys and blends them linearly);
  ``at keys``: the same at the keys only; ``keys/curve`` says whether every F-curve has
  exactly one keyframe per key;
* ``optimal euler``: the keys and FBX error of ``--method optimal --rebuild euler --max-error E``
  (the default rebuild of an FBX export): keys budgeted on the channel rebuild (a count search),
  so within E where the FBX is played.

The machine is shared (2 cores, other jobs running); no times are reported.
The first columns' keys are chosen with ``--rebuild slerp`` (the glTF default).
"""

from __future__ import annotations

import platform
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT = REPO.parent / "shared" / "data"
sys.path.insert(0, str(REPO / "tools"))
BUDGETS = (2.0, 5.0)


def main(argv=None) -> int:
    import blender_eval as be
    import bpy
    import ufbx_eval

    import keyposes as kp
    from keyposes.exporters import export
    from keyposes.exporters._fbx import euler_played_positions
    from keyposes.exporters._pose import key_poses

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    files = sorted(data.rglob("*.bvh"))
    out_dir = Path("/tmp") / "keyposes-export-fbx"
    out_dir.mkdir(exist_ok=True)
    lines = [
        f"keyposes FBX export: budget E met by the slerp rebuild, as FBX plays it (Euler curves), in ufbx and in "
        f"Blender {bpy.app.version_string}; {platform.machine()}, shared machine",
        "cm, largest over joints and frames of the span (T-pose left out); keys: optimal --max-error E",
        "",
        f"{'clip':34s} {'E':>3s} {'keys':>5s} {'slerp':>6s} {'FBX':>7s} {'FBX-slerp':>9s} {'ufbx':>7s} "
        f"{'Blender':>7s} {'at keys':>7s} {'keys/curve':>10s}   optimal euler: keys, FBX",
        "-" * 126,
    ]
    gaps, over, euler_over = [], 0, 0
    for f in files:
        motion = kp.read(f)
        for budget in BUDGETS:
            ex = kp.extract(motion, kp.Settings(method="optimal", rebuild="slerp", budget=kp.Budget(max_error=budget)))
            keys = np.asarray(ex.keys)
            poses = key_poses(motion, keys)
            rows = poses.key_rows
            orig = poses.positions_cm(poses.frame_rotations, poses.frame_translations)
            path = out_dir / f"{f.stem}_{budget:g}cm.fbx"
            summary = export(motion, keys, path)
            euler = euler_played_positions(motion, poses)
            names = list(poses.names) + [f"{poses.names[j]}_end" for j, _ in poses.end_sites]
            u = ufbx_eval.read(path, motion.fps, names)
            n = motion.skeleton.n_joints
            ufbx_cm = ufbx_eval.world_positions_cm(u, np.arange(poses.n_span) * motion.frame_time)[:, :n]
            scene = be.import_fbx(path)
            obj = be.armature(scene)
            counts = {len(fc.keyframe_points) for fc in be.action_fcurves(obj.animation_data.action)}
            frames = be.fbx_key_frames(scene, np.arange(poses.n_span) * motion.frame_time)
            blender = be.world_heads_yup_cm(obj, motion.skeleton.names, frames)
            slerp_max = ex.result.errors.position_max_cm
            fbx_max = summary["played_position_max_cm"]
            gap = summary["fbx_vs_slerp_max_cm"]
            gaps.append(gap)
            over += fbx_max > budget
            ufbx_gap = np.linalg.norm(ufbx_cm - euler, axis=-1).max()
            blender_err = np.linalg.norm(blender - orig, axis=-1)
            ok = "yes" if counts == {len(keys)} else f"NO {sorted(counts)}"
            euler_ex = kp.extract(
                motion, kp.Settings(method="optimal", rebuild="euler", budget=kp.Budget(max_error=budget))
            )
            g_keys = np.asarray(euler_ex.keys)
            g_max = (
                np.linalg.norm(
                    euler_played_positions(motion, key_poses(motion, g_keys)) - orig[: int(g_keys[-1] - g_keys[0] + 1)],
                    axis=-1,
                ).max()
                if g_keys[0] == keys[0]
                else float("nan")
            )
            euler_over += g_max > budget
            lines.append(
                f"{f.name[:34]:34s} {budget:3g} {len(keys):5d} {slerp_max:6.3f} {fbx_max:7.3f} {gap:9.3f} "
                f"{ufbx_gap:7.4f} {blender_err.max():7.3f} {blender_err[rows].max():7.4f} {ok:>10s}   "
                f"{len(g_keys):4d}, {g_max:6.3f}"
            )
            print(lines[-1], flush=True)
    lines += [
        "-" * 126,
        f"FBX over its budget in {over} of {len(gaps)} rows; FBX-slerp gap: median {np.median(gaps):.3f} cm, "
        f"largest {max(gaps):.3f} cm; keys chosen on the euler rebuild: FBX over its budget in {euler_over} rows",
    ]
    text = "\n".join(lines) + "\n"
    (HERE / "results" / "export_fbx.txt").write_text(text)
    print(lines[-1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
