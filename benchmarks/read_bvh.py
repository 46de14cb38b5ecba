"""Time keyposes' BVH reader against pybvh 0.9 and numpy.loadtxt on the motion block alone.

Run: ``python benchmarks/read_bvh.py [file.bvh] [--out benchmarks/results/read_bvh.txt]``.
Each reader runs ``--repeats`` times in turn (interleaved, order rotated, so a busy
machine slows all of them alike) and the best time of each is reported.
"""

from __future__ import annotations

import argparse
import io
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO.parent / "shared" / "data" / "cmu" / "13_29.bvh"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", default=str(DEFAULT))
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--out", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)

    import pybvh

    from keyposes.io import read_bvh, write_bvh

    path = Path(args.path)
    text = path.read_text()
    start = text.index("\n", text.index("Frame Time")) + 1
    block = text[start:]

    def keyposes_read():
        return read_bvh(path)

    def pybvh_read():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return pybvh.read_bvh_file(path, world_up="+y")

    def loadtxt_block():
        return np.loadtxt(io.StringIO(block))

    motion = keyposes_read()
    out_path = Path("/tmp") / f"keyposes_bench_{path.stem}.bvh"

    def keyposes_write():
        return write_bvh(motion, out_path)

    runs = {
        "keyposes.io.read_bvh (whole file)": keyposes_read,
        "pybvh 0.9 read_bvh_file (whole file)": pybvh_read,
        "numpy.loadtxt (motion block only)": loadtxt_block,
        "keyposes.io.write_bvh (whole file)": keyposes_write,
    }
    best = {name: float("inf") for name in runs}
    readers = [name for name in runs if "write" not in name]
    # Readers are interleaved and their order rotated each repeat, so that load from
    # other processes and the allocator's state hit each alike; the writer, whose
    # 4 MB of string churn slows whatever runs next, is timed in a loop of its own.
    for rep in range(args.repeats):
        for k in range(len(readers)):
            name = readers[(rep + k) % len(readers)]
            t0 = time.perf_counter()
            runs[name]()
            best[name] = min(best[name], time.perf_counter() - t0)
    for _ in range(max(3, args.repeats // 5)):
        t0 = time.perf_counter()
        keyposes_write()
        best["keyposes.io.write_bvh (whole file)"] = min(
            best["keyposes.io.write_bvh (whole file)"], time.perf_counter() - t0
        )
    out_path.unlink(missing_ok=True)

    ours = best["keyposes.io.read_bvh (whole file)"]
    lines = [
        f"file: {path.name} ({motion.n_frames} frames x {motion.n_channels} channels, "
        f"{path.stat().st_size / 1e6:.2f} MB)",
        f"python {platform.python_version()}, numpy {np.__version__}, pybvh {pybvh.__version__}, "
        f"best of {args.repeats} interleaved repeats",
        "",
        f"{'reader':40s} {'best (ms)':>10s} {'keyposes read / this':>22s}",
    ]
    for name, t in best.items():
        lines.append(f"{name:40s} {t * 1e3:10.1f} {ours / t:22.2f}")
    report = "\n".join(lines) + "\n"
    print(report, end="")
    if args.out:
        Path(args.out).write_text(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
