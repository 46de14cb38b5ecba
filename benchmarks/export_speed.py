"""Cubic export against linear export, CPU seconds, at 400+ keys.

Run: ``PYTHONPATH=src python benchmarks/export_speed.py [BVH]`` (default
``../shared/data/cmu/13_29.bvh``). Writes ``benchmarks/results/export_speed.txt``.

For 200, 459 (10 %) and 918 (20 %) uniform keys of the clip (T-pose left out), the CPU time of
``keyposes.exporters.export`` to a ``.glb`` (key poses, the samplers, the cubic tangent fit, the
file, and the played error at every frame), linear and cubic, best of 3 after one warm-up run;
the ratio cubic / linear is measured in the same run. The machine is shared by other jobs:
ratios, not absolute times, are the result.
"""

from __future__ import annotations

import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent.parent / "shared" / "data" / "cmu" / "13_29.bvh"
COUNTS = (200, 459, 918)


def _cpu(fn, repeat=3) -> float:
    fn()  # warm-up (imports, caches)
    best = np.inf
    for _ in range(repeat):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def main(argv=None) -> int:
    import keyposes
    from keyposes.exporters import export
    from keyposes.selection.uniform import uniform_keys

    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else DEFAULT
    if not path.exists():
        print(f"{path}: not found", file=sys.stderr)
        return 1
    motion = keyposes.read(path)
    first = 1 if motion.reference_frame == 0 else 0
    n = motion.n_frames - first
    lines = [
        f"export to .glb, linear vs cubic, on {path.name}: {n} frames used, {motion.skeleton.n_joints} joints",
        f"{platform.machine()}, numpy {np.__version__}; CPU seconds (time.process_time), best of 3 after a warm-up; "
        "machine shared with other jobs (ratios in the same run)",
        "",
        f"{'keys':>6} {'linear s':>10} {'cubic s':>10} {'cubic / linear':>15}",
        "-" * 45,
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for count in COUNTS:
            keys = uniform_keys(n, count) + first
            lin = _cpu(lambda k=keys: export(motion, k, Path(tmp) / "a.glb"))
            cub = _cpu(lambda k=keys: export(motion, k, Path(tmp) / "b.glb", interpolation="cubic"))
            lines.append(f"{count:6d} {lin:10.3f} {cub:10.3f} {cub / lin:15.2f}")
    lines.append("-" * 45)
    lines.append("target: cubic within 2x of linear at 400+ keys (issue 18)")
    text = "\n".join(lines) + "\n"
    (HERE / "results" / "export_speed.txt").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
