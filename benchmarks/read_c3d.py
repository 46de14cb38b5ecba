"""Time keyposes' C3D decoder against ezc3d on the same files.

Run: ``PYTHONPATH=src python benchmarks/read_c3d.py [FILE.c3d ...] [--out benchmarks/results/read_c3d.txt]``
(default: ``../shared/data/c3d/walkingOptiTrack.c3d``). Both readers run ``--repeats``
times in turn (interleaved, so a busy machine slows both alike); the best time of each
and their ratio are reported. keyposes' time is the whole ``read_c3d`` (decoding, gaps,
labels, units); ezc3d's is ``ezc3d.c3d(path)`` plus turning its points into one array,
which is what the old reader did.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO.parent / "shared" / "data" / "c3d" / "walkingOptiTrack.c3d"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", default=[str(DEFAULT)])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--out", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)

    import ezc3d

    from keyposes.io.c3d import read_c3d

    lines = [
        f"# python {platform.python_version()}, numpy {np.__version__}, ezc3d {ezc3d.__version__}, "
        f"best of {args.repeats} interleaved repeats",
        "| file | frames x markers | keyposes (ms) | ezc3d (ms) | keyposes / ezc3d |",
        "|---|---|---|---|---|",
    ]
    for p in map(Path, args.paths):

        def ours(p=p):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return read_c3d(p)

        def theirs(p=p):
            c = ezc3d.c3d(str(p))
            return np.asarray(c["data"]["points"], dtype=np.float64)

        best = {"keyposes": float("inf"), "ezc3d": float("inf")}
        for _ in range(args.repeats):
            for name, fn in (("keyposes", ours), ("ezc3d", theirs)):
                t0 = time.perf_counter()
                fn()
                best[name] = min(best[name], time.perf_counter() - t0)
        m = ours()
        lines.append(
            f"| {p.name} | {m.n_frames} x {m.n_markers} | {best['keyposes'] * 1e3:.1f} | "
            f"{best['ezc3d'] * 1e3:.1f} | {best['keyposes'] / best['ezc3d']:.2f} |"
        )
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
