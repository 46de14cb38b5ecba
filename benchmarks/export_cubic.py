"""Cubic (glTF CUBICSPLINE, least-squares tangents) against linear (slerp) export on the CMU clips.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/export_cubic.py [DATA_DIR]`` (default
``../shared/data/cmu``). Writes ``benchmarks/results/export_cubic.txt``.

For every clip (T-pose left out, as keyposes does):

1. *Same keys*: the ``optimal`` keys (the library's default optimum: total squared channel
   error of the linear rebuild) at 2 %, 4 % and 8 % of the frames; the joint-position error in
   cm of what an engine plays from the exported file, ``linear`` (slerp, = keyposes' rebuild)
   and ``cubic`` (Hermite with the fitted tangents, rotations normalised), largest and mean
   over joints and frames.
2. *Same budget*: the fewest ``optimal`` keys (keyposes' ``fewest_keys``, bisection over the
   counts) whose largest played error is within 1, 2 and 5 cm, for linear and for cubic.

The errors are computed by :func:`keyposes.exporters.played_positions`, the same evaluation the
tests check against the written files (to 0.01 cm).
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent.parent / "shared" / "data" / "cmu"
RATES = (0.02, 0.04, 0.08)
BUDGETS_CM = (1.0, 2.0, 5.0)


def main(argv=None) -> int:
    import keyposes
    from keyposes.exporters import played_positions
    from keyposes.exporters._pose import key_poses
    from keyposes.features import make_clip
    from keyposes.selection import n_keys_for_rate
    from keyposes.selection.fewest import fewest_keys
    from keyposes.selection.optimal.channels import optimal_path

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    files = sorted(data.glob("*.bvh"))
    if not files:
        print(f"no .bvh files in {data}", file=sys.stderr)
        return 1
    lines = [
        "cubic (CUBICSPLINE, least-squares tangents) vs linear (slerp) export, optimal keys, CMU clips",
        f"{platform.machine()}, numpy {np.__version__}; errors: joint distance (cm) between the played and the "
        "original pose, every joint and frame",
        "",
        "same keys                 keys   linear max  cubic max   linear mean  cubic mean   mean ratio",
        "-" * 96,
    ]
    budget_lines = [
        "",
        "same budget (fewest optimal keys whose largest played error is within it)",
        "clip           budget   linear keys  cubic keys   keys saved",
        "-" * 64,
    ]
    ratios, saved = [], []
    t0 = time.perf_counter()
    for f in files:
        motion = keyposes.read(f)
        clip = make_clip(motion)
        n = clip.n_frames
        top = n_keys_for_rate(0.15, n)
        path = optimal_path(clip.channels, max_keys=top)
        original = None

        def errors(keys_clip, interpolation, motion=motion, start=clip.start):
            nonlocal original
            kp = key_poses(motion, np.asarray(keys_clip) + start)
            played = played_positions(kp, interpolation)
            if original is None or original.shape != played.shape:
                original = kp.positions_cm(kp.frame_rotations, kp.frame_translations)
            d = np.linalg.norm(played - original, axis=-1)
            return float(d.max()), float(d.mean())

        for rate in RATES:
            k = n_keys_for_rate(rate, n)
            keys = path.keys(k)
            lmax, lmean = errors(keys, "linear")
            cmax, cmean = errors(keys, "cubic")
            ratios.append(cmean / lmean)
            lines.append(f"{f.stem:8s} {rate:4.0%} of {n:5d}  {k:5d}   {lmax:9.2f}  {cmax:9.2f}   "
                         f"{lmean:10.3f}  {cmean:10.3f}   {cmean / lmean:9.2f}")
        for budget in BUDGETS_CM:
            counts = []
            for interp in ("linear", "cubic"):
                try:
                    keys = fewest_keys(path.keys, lambda k, i=interp: errors(k, i)[0], budget, n_max=top)
                    counts.append(len(keys))
                except ValueError:
                    counts.append(None)
            lk, ck = counts
            if lk and ck:
                saved.append(1 - ck / lk)
                budget_lines.append(f"{f.stem:14s} {budget:4.1f} cm  {lk:10d}  {ck:10d}   {1 - ck / lk:9.0%}")
            else:
                budget_lines.append(f"{f.stem:14s} {budget:4.1f} cm  {lk or '>' + str(top):>10}  "
                                    f"{ck or '>' + str(top):>10}")
    lines.append("-" * 96)
    lines.append(f"cubic / linear mean error at the same keys: median {np.median(ratios):.2f}, "
                 f"range {min(ratios):.2f} .. {max(ratios):.2f}")
    budget_lines.append("-" * 64)
    if saved:
        budget_lines.append(f"keys saved by cubic at the same budget: median {np.median(saved):.0%}, "
                            f"range {min(saved):.0%} .. {max(saved):.0%}")
    budget_lines.append(f"({time.perf_counter() - t0:.0f} s)")
    text = "\n".join(lines + budget_lines) + "\n"
    out = HERE / "results" / "export_cubic.txt"
    out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
