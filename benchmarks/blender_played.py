"""The budget where the keys are played: Blender 5.0 (bpy) evaluating keyposes' results.

Run in the Blender venv (``bpy`` installed; see ``.ci/run``), on a shared machine with
``nice``::

    PYTHONPATH=src nice -n 10 .venv-blender/bin/python benchmarks/blender_played.py [DATA_DIR]

Writes ``benchmarks/results/blender_played.txt``. For the developer walk (CMU 02_01), dance
(05_02) and long clip (13_29) at 1, 2 and 5 cm, three ways of getting key poses into Blender:

* ``linear .glb``: ``keyposes export CLIP -o K.glb --method optimal --max-error E`` (with
  ``--target blender`` where the CLI has it), imported with the add-on's "Import key poses";
* ``cubic .glb``: the same with ``--interpolation cubic`` (the glTF specification's target:
  the add-on's import writes the file's tangents as Bezier handles, which Blender's own
  importer drops);
* ``add-on``: Blender's own BVH import (its default Euler rotations), then the add-on's
  "Reduce to key poses", method ``exact``, linear and Bezier keys.

For every row the armature is evaluated by Blender at every frame (file frames from the first
key to the last; the add-on: every frame after the T-pose), every bone's head against the
original (keyposes' forward kinematics of the file for the exports, Blender's BVH import for
the add-on), largest distance in cm. ``stored floats``: for exports, keyposes'
``stored_floats`` when its record has it, else keys x (1 + C) (linear) / keys x (1 + 3 C)
(cubic) with C the clip's channels; for the add-on, what the new action stores (2 floats per
linear F-curve key: frame and value; 6 per Bezier key: with its two handles).
"""

from __future__ import annotations

import contextlib
import io
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT = REPO.parent / "shared" / "data"
CLIPS = ("cmu/02_01.bvh", "cmu/05_02.bvh", "cmu/13_29.bvh")
BUDGETS = (1.0, 2.0, 5.0)
TOLERANCE_CM = 1e-3
sys.path.insert(0, str(REPO / "tools"))


def install_addon(tmp: Path) -> None:
    """Build the add-on zip and enable it in a throw-away extension repository."""
    import bpy
    import build_blender_addon

    zip_path = build_blender_addon.build(tmp / "keyposes_reduce.zip")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.preferences.extension_repo_add(
        name="keyposes_bench", type="LOCAL", custom_directory=str(tmp / "ext"), use_custom_directory=True
    )
    module = next(r.module for r in bpy.context.preferences.extensions.repos if r.name == "keyposes_bench")
    with contextlib.redirect_stdout(io.StringIO()):
        bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo=module, enable_on_install=True)


def cli_export(clip: Path, out: Path, budget: float, interpolation: str) -> dict:
    """``keyposes export`` in process; its JSON record."""
    from keyposes.cli import export as export_cli
    from keyposes.cli import main

    argv = [
        "export",
        str(clip),
        "-o",
        str(out),
        "--method",
        "optimal",
        "--max-error",
        str(budget),
        "--interpolation",
        interpolation,
        "--json",
    ]
    if interpolation == "linear" and "--target" in Path(export_cli.__file__).read_text():
        argv += ["--target", "blender"]  # keys budgeted on the nlerp Blender plays
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main(argv)
    if code != 0:
        raise RuntimeError(f"keyposes {' '.join(argv)} exited {code}")
    return json.loads(buf.getvalue())


def played_export(motion, path: Path) -> tuple[int, float]:
    """Import with the add-on's operator; (keys, max joint cm as Blender plays) over the span."""
    import blender_eval as be
    import bpy

    from keyposes.kinematics import joint_positions

    bpy.ops.wm.read_homefile(use_empty=True)
    with contextlib.redirect_stdout(io.StringIO()):
        bpy.ops.keyposes.import_key_poses(filepath=str(path))
    obj = be.armature(bpy.context.scene)
    keys = list(obj.animation_data.action["keyposes"]["keys"])
    span = np.arange(keys[0], keys[-1] + 1)
    played = be.world_heads_yup_cm(obj, motion.skeleton.names, span.astype(float))
    original = joint_positions(motion)[span] * motion.cm_per_unit
    return len(keys), float(np.linalg.norm(played - original, axis=-1).max())


def _heads_cm(obj, frames) -> np.ndarray:
    import bpy

    pbones = list(obj.pose.bones)
    mw = np.array(obj.matrix_world)
    out = np.empty((len(frames), len(pbones), 3))
    for i, f in enumerate(frames):
        bpy.context.scene.frame_set(int(f))
        out[i] = [tuple(pb.head) for pb in pbones]
    return (out @ mw[:3, :3].T + mw[:3, 3]) * 100.0


def addon_rows(clip: Path, motion, budgets, interpolation: str):
    """The add-on on Blender's BVH import: (budget, keys, floats, played max cm, CPU s) per budget."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    with contextlib.redirect_stdout(io.StringIO()):
        bpy.ops.import_anim.bvh(
            filepath=str(clip),
            global_scale=motion.cm_per_unit / 100.0,
            update_scene_fps=True,
            update_scene_duration=True,
        )
    obj = bpy.context.active_object
    source = obj.animation_data.action
    first = 2 if motion.reference_frame == 0 else 1  # Blender frame 1 is BVH frame 0
    frames = np.arange(first, int(round(source.frame_range[1])) + 1)
    original = _heads_cm(obj, frames)
    per_key = 2 if interpolation == "LINEAR" else 6
    for budget in budgets:
        obj.animation_data.action = source
        t0 = time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            bpy.ops.keyposes.reduce_to_key_poses(
                frame_start=int(first), budget="ERROR", max_error_cm=budget, method="exact", interpolation=interpolation
            )
        cpu = time.process_time() - t0
        action = obj.animation_data.action
        info = dict(action["keyposes"])
        played = float(np.linalg.norm(_heads_cm(obj, frames) - original, axis=-1).max())
        curves = (
            action.layers[0].strips[0].channelbags[0].fcurves if getattr(action, "layers", None) else action.fcurves
        )
        floats = sum(len(fc.keyframe_points) for fc in curves) * per_key
        yield budget, int(info["n_keys"]), floats, played, cpu


def main(argv=None) -> int:
    import bpy

    import keyposes

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    tmp = Path(tempfile.mkdtemp(prefix="keyposes-blender-played-"))
    install_addon(tmp)
    lines = [
        f"Blender {bpy.app.version_string} (bpy wheel) playing keyposes' key poses; {platform.machine()}; "
        "shared machine (9 agents, 2 cores), CPU seconds are indicative only",
        "max cm: largest joint distance, every bone at every frame, as Blender evaluates the armature",
        f"within: max <= budget + {TOLERANCE_CM} cm",
        "",
        f"{'clip':8s} {'budget':>6s}  {'what':24s} {'keys':>5s} {'stored floats':>13s} {'max cm':>8s}  "
        f"{'within':6s} {'CPU s':>6s}",
        "-" * 88,
    ]
    print("\n".join(lines), flush=True)
    rows = []
    for rel in CLIPS:
        clip = data / rel
        if not clip.is_file():
            lines.append(f"{rel}: absent, skipped")
            continue
        motion = keyposes.read(clip)
        n_channels = motion.values.shape[1]
        name = clip.stem
        for budget in BUDGETS:
            for interpolation in ("linear", "cubic"):
                out = tmp / f"{name}_{budget:g}_{interpolation}.glb"
                t0 = time.process_time()
                record = cli_export(clip, out, budget, interpolation)
                n_keys, played = played_export(motion, out)
                cpu = time.process_time() - t0
                floats = record.get("stored_floats") or n_keys * (
                    1 + (3 if interpolation == "cubic" else 1) * n_channels
                )
                rows.append((name, budget, f"{interpolation} .glb", n_keys, floats, played, cpu))
                _line(lines, rows[-1])
        for interpolation in ("LINEAR", "BEZIER"):
            for budget, n_keys, floats, played, cpu in addon_rows(clip, motion, BUDGETS, interpolation):
                rows.append((name, budget, f"add-on exact {interpolation.lower()}", n_keys, floats, played, cpu))
                _line(lines, rows[-1])
    over = [r for r in rows if r[5] > r[1] + TOLERANCE_CM]
    lines.append("-" * 88)
    lines.append(
        f"{len(rows)} rows; over budget: {len(over)}"
        + "".join(f"\n  OVER: {r[0]} {r[1]:g} cm {r[2]}: {r[5]:.4f} cm" for r in over)
    )
    text = "\n".join(lines) + "\n"
    (HERE / "results" / "blender_played.txt").write_text(text)
    print(lines[-1])
    return 0


def _line(lines, row) -> None:
    name, budget, what, n_keys, floats, played, cpu = row
    ok = "yes" if played <= budget + TOLERANCE_CM else "NO"
    lines.append(f"{name:8s} {budget:6g}  {what:24s} {n_keys:5d} {floats:13,d} {played:8.4f}  {ok:6s} {cpu:6.1f}")
    print(lines[-1], flush=True)


if __name__ == "__main__":
    sys.exit(main())
