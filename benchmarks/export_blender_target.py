"""The exact cm budget as Blender plays it: slerp-rebuild keys against ``--target blender`` (nlerp) keys.

Run in the Blender venv (``bpy`` installed; see ``.ci/run``)::

    PYTHONPATH=src .venv-blender/bin/python benchmarks/export_blender_target.py [DATA_DIR]

Writes ``benchmarks/results/export_blender_target.txt``. For CMU 02_01, 05_02 and 13_29 at 1, 2
and 5 cm: the exact fewest keys (``--method optimal --max-error E``) with ``--rebuild slerp`` and
with ``--rebuild nlerp`` (the ``--target blender`` default), each exported to ``.glb``, imported
into a fresh bpy scene at the clip's rate, the armature evaluated at every frame of the span; the
largest joint distance (cm) to the original frames.
"""

from __future__ import annotations

import platform
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT = REPO.parent / "shared" / "data" / "cmu"
sys.path.insert(0, str(REPO / "tools"))
CLIPS = ("02_01", "05_02", "13_29")
BUDGETS = (1.0, 2.0, 5.0)


def main(argv=None) -> int:
    import tempfile

    import blender_eval as be
    import bpy

    import keyposes
    from keyposes.exporters import export
    from keyposes.exporters._pose import key_poses

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    lines = [
        "the exact cm budget as Blender plays it (bpy " + bpy.app.version_string + f", {platform.machine()}): "
        "largest joint distance (cm) to the original, every frame",
        "",
        f"{'clip':8s} {'budget':>7}  {'slerp keys':>10} {'Blender plays':>14}   "
        f"{'nlerp keys':>10} {'Blender plays':>14}",
        "-" * 74,
    ]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "keys.glb"
        for name in CLIPS:
            path = data / f"{name}.bvh"
            if not path.is_file():
                lines.append(f"{name}: absent")
                continue
            motion = keyposes.read(path)
            for budget in BUDGETS:
                row = []
                for rebuild in ("slerp", "nlerp"):
                    settings = keyposes.Settings(
                        method="optimal", budget=keyposes.Budget(max_error=budget), rebuild=rebuild
                    )
                    keys = keyposes.extract(motion, settings).keys
                    export(motion, keys, out, target="blender")
                    scene = be.import_gltf(out)
                    obj = be.armature(scene)
                    rows = keys - keys[0]
                    frames = np.arange(rows[-1] + 1) * motion.frame_time * scene.render.fps
                    played = be.world_heads_yup_cm(obj, motion.skeleton.names, frames)
                    kp = key_poses(motion, keys)
                    original = kp.positions_cm(kp.frame_rotations, kp.frame_translations)
                    row.append((len(keys), float(np.linalg.norm(played - original, axis=-1).max())))
                (ns, es), (nn, en) = row
                over = " over" if es > budget + 1e-3 else ""
                lines.append(f"{name:8s} {budget:5.1f} cm  {ns:10d} {es:14.4f}{over:5s} {nn:7d} {en:14.4f}")
    lines.append("-" * 74)
    text = "\n".join(lines) + "\n"
    (HERE / "results" / "export_blender_target.txt").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
