"""Cubic (glTF CUBICSPLINE, least-squares tangents) against linear (slerp) export on the CMU clips.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/export_cubic.py [DATA_DIR]`` (default
``../shared/data/cmu``). Writes ``benchmarks/results/export_cubic.txt``.

For every clip (T-pose left out, as keyposes does):

1. *Same keys*: the ``optimal`` keys (the library's default optimum: total squared channel
   error of the linear rebuild) at 2 %, 4 % and 8 % of the frames; the joint-position error in
   cm of what an engine plays from the exported file, ``linear`` (slerp, = keyposes' rebuild)
   and ``cubic`` (Hermite with the fitted tangents, rotations normalised), largest and mean
   over joints and frames.
2. *Same budget*: the exact fewest keys whose largest played joint error is within 1, 2 and
   5 cm, for linear keys (``position_optimal.fewest_keys``, slerp) and for cubic keys
   (``cubic.fewest_cubic_keys``, the cubic rebuild in the segment test), with the floats each
   stores (``n_keys x (1 + values per key)``, three values per component for cubic; values per
   key = the file's channels, as in every ``.keys.json`` record; the glTF file's own count, 4
   per rotation and 3 per translation, gives the same ratio to 1 %), the played error
   re-measured by the exporter's playback, and the CPU seconds of each search.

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
    from keyposes.selection.optimal.channels import optimal_path
    from keyposes.selection.optimal.cubic import fewest_cubic_keys
    from keyposes.selection.optimal.positions import fewest_keys
    from keyposes.storage import stored_floats

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    files = sorted(data.glob("*.bvh"))
    if not files:
        print(f"no .bvh files in {data}", file=sys.stderr)
        return 1
    lines = [
        "cubic (CUBICSPLINE, least-squares tangents) vs linear (slerp) export, CMU clips",
        f"{platform.machine()}, numpy {np.__version__}; errors: joint distance (cm) between the played and the "
        "original pose, every joint and frame; CPU seconds on a machine shared with other jobs",
        "",
        "same keys (optimal, channel sse)  keys   linear max  cubic max   linear mean  cubic mean   mean ratio",
        "-" * 104,
    ]
    budget_lines = [
        "",
        "same budget: the exact fewest keys within it (linear: position optimum, slerp; cubic: cubic segment test)",
        "clip     budget  linear keys  floats    cpu s | cubic keys  floats    cpu s  exact | cubic/linear floats"
        "  played max (lin, cub)",
        "-" * 124,
    ]
    ratios, float_ratios = [], []
    t0 = time.perf_counter()
    for f in files:
        motion = keyposes.read(f)
        clip = make_clip(motion)
        n = clip.n_frames
        values = motion.values.shape[1]
        path = optimal_path(clip.channels, max_keys=n_keys_for_rate(max(RATES), n))

        def errors(keys_clip, interpolation, motion=motion, start=clip.start):
            kp = key_poses(motion, np.asarray(keys_clip) + start)
            played = played_positions(kp, interpolation)
            original = kp.positions_cm(kp.frame_rotations, kp.frame_translations)
            d = np.linalg.norm(played - original, axis=-1)
            return float(d.max()), float(d.mean())

        for rate in RATES:
            k = n_keys_for_rate(rate, n)
            keys = path.keys(k)
            lmax, lmean = errors(keys, "linear")
            cmax, cmean = errors(keys, "cubic")
            ratios.append(cmean / lmean)
            lines.append(
                f"{f.stem:8s} {rate:4.0%} of {n:5d}            {k:5d}   {lmax:9.2f}  {cmax:9.2f}   "
                f"{lmean:10.3f}  {cmean:10.3f}   {cmean / lmean:9.2f}"
            )
        for budget in BUDGETS_CM:
            c0 = time.process_time()
            lin = fewest_keys(clip, budget)
            c1 = time.process_time()
            cub = fewest_cubic_keys(clip, budget)
            c2 = time.process_time()
            lf = stored_floats(lin.n_keys, values, "linear")
            cf = stored_floats(cub.n_keys, values, "cubic")
            float_ratios.append((f.stem, budget, cf / lf))
            lmax = errors(lin.keys, "linear")[0]
            cmax = errors(cub.keys, "cubic")[0]
            budget_lines.append(
                f"{f.stem:8s} {budget:4.1f} cm  {lin.n_keys:11d} {lf:7d} {c1 - c0:8.2f} | {cub.n_keys:10d} {cf:7d} "
                f"{c2 - c1:8.2f}  {str(cub.exact):5s} | {cf / lf:19.2f}  {lmax:8.3f} {cmax:8.3f}"
            )
    lines.append("-" * 104)
    lines.append(
        f"cubic / linear mean error at the same keys: median {np.median(ratios):.2f}, "
        f"range {min(ratios):.2f} .. {max(ratios):.2f}"
    )
    budget_lines.append("-" * 124)
    fewer = [f"{c} {b:g} cm" for c, b, r in float_ratios if r < 1]
    budget_lines.append(
        f"cubic stores fewer floats than linear in {len(fewer)} of {len(float_ratios)} rows"
        + (f": {', '.join(fewer)}" if fewer else "")
    )
    budget_lines.append(f"({time.perf_counter() - t0:.0f} s)")
    text = "\n".join(lines + budget_lines) + "\n"
    out = HERE / "results" / "export_cubic.txt"
    out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
