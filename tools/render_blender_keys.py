"""Draw the keys Blender imported from a keyposes glTF, as its graph editor shows them.

Run in the Blender venv::

    PYTHONPATH=src .venv-blender/bin/python tools/render_blender_keys.py [CLIP.bvh] [-o docs/img/blender_keys.png]

Blender as a module has no window to screenshot, so this reads the imported action's F-curves
from ``bpy.data`` (each curve evaluated at every frame by ``FCurve.evaluate`` and its
``keyframe_points``) and draws them with matplotlib in the graph editor's manner: a curve per
channel, a diamond per keyframe. Faint lines are the same channels imported from an export of
every frame, the motion before reduction.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))

CURVES = [  # (bone, data path, index, label)
    ("LeftUpLeg", "rotation_quaternion", 1, "LeftUpLeg quaternion x"),
    ("LeftUpLeg", "rotation_quaternion", 3, "LeftUpLeg quaternion z"),
    ("RightUpLeg", "rotation_quaternion", 1, "RightUpLeg quaternion x"),
    ("LeftArm", "rotation_quaternion", 2, "LeftArm quaternion y"),
    ("Hips", "location", 1, "Hips location y"),
]
COLOURS = ["#e8685d", "#6fbf5f", "#5c9be6", "#e6c15c", "#c77fe0"]


def _curves(path):
    import blender_eval as be

    scene = be.import_gltf(path)
    obj = be.armature(scene)
    by_key = {(fc.data_path, fc.array_index): fc for fc in be.action_fcurves(obj.animation_data.action)}
    return scene, by_key


def main(argv=None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import keyposes
    from keyposes.exporters import export
    from keyposes.features import make_clip
    from keyposes.selection import n_keys_for_rate
    from keyposes.selection.optimal.channels import optimal_path

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("clip", nargs="?", default=str(REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh"))
    p.add_argument("-o", "--output", default=str(REPO / "docs" / "img" / "blender_keys.png"))
    p.add_argument("--rate", type=float, default=0.04)
    args = p.parse_args(argv)
    motion = keyposes.read(args.clip)
    clip = make_clip(motion)
    k = n_keys_for_rate(args.rate, clip.n_frames)
    keys = optimal_path(clip.channels, max_keys=k).keys(k) + clip.start
    tmp = Path("/tmp") / "keyposes-render"
    tmp.mkdir(exist_ok=True)
    export(motion, np.arange(clip.start, motion.n_frames), tmp / "dense.glb")
    export(motion, keys, tmp / "keys.glb")
    _, dense = _curves(tmp / "dense.glb")
    dense_values = {
        key: (np.array([kp.co[0] for kp in fc.keyframe_points]), np.array([kp.co[1] for kp in fc.keyframe_points]))
        for key, fc in dense.items()
    }
    scene, reduced = _curves(tmp / "keys.glb")
    import bpy

    fig, ax = plt.subplots(figsize=(11, 5.2), dpi=110)
    fig.patch.set_facecolor("#303030")
    ax.set_facecolor("#3d3d3d")
    for (bone, prop, index, label), colour in zip(CURVES, COLOURS, strict=True):
        key = (f'pose.bones["{bone}"].{prop}', index)
        if key not in reduced:
            continue
        fc = reduced[key]
        kf = np.array([kp.co for kp in fc.keyframe_points])
        x = np.linspace(kf[0, 0], kf[-1, 0], 800)
        ax.plot(*dense_values[key], color=colour, lw=3.5, alpha=0.18)
        ax.plot(x, [fc.evaluate(float(t)) for t in x], color=colour, lw=1.4, label=label)
        ax.plot(kf[:, 0], kf[:, 1], "D", ms=5.5, mfc="#f0f0f0", mec="#111111", mew=0.8)
    ax.grid(color="#4a4a4a", lw=0.8)
    ax.tick_params(colors="#c8c8c8")
    for s in ax.spines.values():
        s.set_color("#555555")
    ax.set_xlabel(f"frame (scene at {scene.render.fps} fps)", color="#c8c8c8")
    ax.set_title(
        f"{Path(args.clip).name}: {len(keys)} keys ({args.rate:.0%}) of {clip.n_frames} frames, "
        f"as imported by Blender {bpy.app.version_string} (bpy); faint: every frame",
        color="#e0e0e0",
        fontsize=10,
    )
    leg = ax.legend(loc="center right", fontsize=8, facecolor="#2a2a2a", edgecolor="#555555")
    for t in leg.get_texts():
        t.set_color("#dddddd")
    fig.tight_layout()
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, facecolor=fig.get_facecolor())
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
