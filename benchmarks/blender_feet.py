"""Planted feet where the keys are played: the Blender add-on's foot options, measured in Blender.

Run in the Blender venv (``bpy`` installed; see ``.ci/run``), on a shared machine with
``nice``::

    PYTHONPATH=src nice -n 10 .venv-blender/bin/python benchmarks/blender_feet.py [DATA_DIR]

Writes ``benchmarks/results/blender_feet.txt``. For every developer BVH clip with legs, Blender's
own BVH import (its default Euler rotations), then the add-on's "Reduce to key poses", method
``exact`` at a 2 cm budget: plain, with keys at contacts, with a 0.5 cm foot drift (linear
keys), and with the foot drift and Bezier keys. For every row Blender evaluates the new action
at every frame after the T-pose; ``max cm`` is the largest distance of any bone's head from the
imported action's, ``feet cm`` the largest distance of a foot bone on the frames of its contact
spans (the spans the add-on stores on the action, ``action["keyposes"]["contacts"]``), and
``agree`` the share of (frame, foot bone) labels on which those spans equal the library's
contacts found on the file itself (``keyposes.contacts.clip_contacts``; BVH frame ``f`` is
Blender frame ``f + 1``).
"""

from __future__ import annotations

import contextlib
import io
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT = REPO.parent / "shared" / "data"
BUDGET_CM, DRIFT_CM, TOLERANCE_CM = 2.0, 0.5, 1e-3
VARIANTS = (
    ("plain", {}),
    ("contact keys", {"contact_keys": True}),
    ("foot drift", {"foot_drift_cm": DRIFT_CM}),
    ("foot drift, Bezier", {"foot_drift_cm": DRIFT_CM, "interpolation": "BEZIER"}),
)
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(REPO / "tools"))


def _labels(spans: dict, names, frames) -> np.ndarray:
    """(n_frames, n_names) bool: in one of the spans ``[first, last]`` (Blender frames)."""
    out = np.zeros((len(frames), len(names)), dtype=bool)
    for j, name in enumerate(names):
        for a, b in spans.get(name, []):
            out[(frames >= a) & (frames <= b), j] = True
    return out


def clip_rows(path: Path):
    """The add-on's four variants on one clip: (variant, keys, max cm, feet cm, agree, CPU s)."""
    import blender_eval as be
    import bpy
    from blender_played import _heads_cm

    from keyposes import make_clip
    from keyposes.contacts import clip_contacts

    with contextlib.redirect_stdout(io.StringIO()):
        motion, obj, source = be.import_bvh(path, "NATIVE")
    clip = make_clip(motion)
    found = clip_contacts(clip)
    if not found.has_feet:
        return
    library = {n: [[a + clip.start + 1, b + clip.start + 1] for a, b in s] for n, s in found.spans().items()}
    first = clip.start + 1
    frames = np.arange(first, int(round(source.frame_range[1])) + 1)
    original = _heads_cm(obj, frames)
    names = [pb.name for pb in obj.pose.bones]
    for variant, options in VARIANTS:
        obj.animation_data.action = source
        t0 = time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            bpy.ops.keyposes.reduce_to_key_poses(
                frame_start=int(first), budget="ERROR", max_error_cm=BUDGET_CM, method="exact", **options
            )
        cpu = time.process_time() - t0
        info = obj.animation_data.action["keyposes"].to_dict()
        d = np.linalg.norm(_heads_cm(obj, frames) - original, axis=-1)
        feet = agree = None
        if "contacts" in info:
            spans = info["contacts"]["contacts"]
            planted = _labels(spans, names, frames)
            feet = float(d[planted].max()) if planted.any() else 0.0
            mine, theirs = _labels(spans, found.names, frames), _labels(library, found.names, frames)
            agree = float((mine == theirs).mean())
        yield variant, int(info["n_keys"]), float(d.max()), feet, agree, cpu


def main(argv=None) -> int:
    import bpy

    data = Path(argv[0]) if argv else DEFAULT
    clips = sorted(data.glob("cmu/*.bvh")) + sorted(data.glob("other/*/*.bvh"))
    if not clips:
        print(f"blender_feet: no BVH clips under {data}", file=sys.stderr)
        return 1
    from blender_played import install_addon

    lines = [
        f"Blender {bpy.app.version_string} (bpy wheel) playing the add-on's key poses; {platform.machine()}; "
        "shared machine, CPU seconds are indicative only",
        f"add-on method exact at a {BUDGET_CM:g} cm budget on Blender's own BVH import (Euler curves); "
        f"foot drift {DRIFT_CM:g} cm",
        "max cm: any bone, every frame; feet cm: foot bones on their contact frames; agree: the add-on's",
        "contact labels equal to the library's on the file; within: max <= budget and feet <= drift (+0.001 cm)",
        "",
        f"{'clip':38s} {'variant':20s} {'keys':>5s} {'max cm':>7s} {'feet cm':>7s} {'agree':>6s} {'within':>6s} "
        f"{'CPU s':>6s}",
        "-" * 104,
    ]
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        install_addon(Path(tmp))
        for path in clips:
            for variant, keys, worst, feet, agree, cpu in clip_rows(path):
                limit = DRIFT_CM if "drift" in variant else None
                ok = worst <= BUDGET_CM + TOLERANCE_CM and (limit is None or feet <= limit + TOLERANCE_CM)
                failures += not ok
                line = (
                    f"{path.name:38s} {variant:20s} {keys:5d} {worst:7.4f} "
                    f"{'-' if feet is None else format(feet, '7.4f'):>7s} "
                    f"{'-' if agree is None else format(100 * agree, '5.1f') + '%':>6s} "
                    f"{'yes' if ok else 'NO':>6s} {cpu:6.1f}"
                )
                lines.append(line)
                print(line, file=sys.stderr, flush=True)
    lines += ["", f"rows over a budget: {failures}"]
    out = REPO / "benchmarks" / "results" / "blender_feet.txt"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
