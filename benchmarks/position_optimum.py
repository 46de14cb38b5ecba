"""Speed and memory of the position-space optimum, as ratios to uniform in the same run.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/position_optimum.py [--long]``. Prints a table
and writes it to ``benchmarks/results/position_optimum.txt``.

* Reference: ``uniform`` with 200 keys on CMU 13_29 (4592 frames): select, rebuild by slerp
  (``rebuilt_positions``) and joint position errors, as ``--method uniform --keys 200`` does.
* The exact fewest keys at 1 cm and 2 cm (max measure) on the same clip.
* The count programme (every count up to 10 % of the frames), exact, on the short clips; with
  ``--long`` also on 13_29 with a cap on segment length (minutes; its certificate is reported).

Times are wall-clock, the best of ``REPEATS`` warm runs (numba compiled and cached first), and
process CPU time beside them because the machine is shared. Peak memory is measured in a fresh
process per call (VmHWM less the RSS before the call).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "shared" / "data"
REPEATS = 3


def load(rel):
    from keyposes import features, io

    return features.make_clip(io.read(DATA / rel))


def best_time(fn, repeats=REPEATS):
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus), out


def vm(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def uniform_run(clip, n=200):
    from keyposes.metrics import position_errors
    from keyposes.reconstruction import rebuilt_positions
    from keyposes.selection import uniform

    keys = uniform.uniform_keys(clip.n_frames, n)
    return position_errors(clip.positions, rebuilt_positions(clip, keys))


def memory_child(what):
    """In a fresh process: peak RSS growth of one call (numba caches loaded first)."""
    from keyposes.selection.optimal import position_cost
    from keyposes.selection.optimal import positions as position_optimal

    clip = load("cmu/13_29.bvh")
    small = position_cost.position_model(clip)
    position_optimal.fewest_keys(small, 50.0)  # load the kernels from the cache
    before = vm("VmRSS:")
    if what.startswith("fewest"):
        position_optimal.fewest_keys(clip, float(what.split(":")[1]))
    else:
        uniform_run(clip)
    print(json.dumps({"growth_mib": vm("VmHWM:") - before, "peak_mib": vm("VmHWM:")}))


def child_memory(what):
    env = dict(os.environ)
    out = subprocess.run(
        [sys.executable, __file__, "--memory-child", what], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--long", action="store_true", help="also the capped count programme on 13_29 (minutes)")
    ap.add_argument("--memory-child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child:
        memory_child(args.memory_child)
        return 0

    from keyposes.selection.optimal import position_cost
    from keyposes.selection.optimal import positions as position_optimal

    clip = load("cmu/13_29.bvh")
    model = position_cost.position_model(clip)
    position_optimal.fewest_keys(model, 50.0)
    position_optimal.position_path(model, max_keys=3, max_segment=8)
    rows = []
    w_u, c_u, e_u = best_time(lambda: uniform_run(clip))
    rows.append(
        ("uniform, 200 keys: select + rebuild + errors", w_u, c_u, 1.0, 1.0, f"max {e_u['position_max_cm']:.2f} cm")
    )
    for E in (1.0, 2.0):
        w, c, res = best_time(lambda E=E: position_optimal.fewest_keys(clip, E))
        rows.append(
            (
                f"position optimal, fewest keys at {E:g} cm (max)",
                w,
                c,
                w / w_u,
                c / c_u,
                f"{res.n_keys} keys, exact={res.exact}, worst {res.error:.3f} cm, "
                f"{res.segments_costed} segments costed",
            )
        )
    mem = {w: child_memory(w) for w in ("uniform", "fewest:1", "fewest:2")}

    counts = []
    for rel in ("cmu/09_01.bvh", "cmu/02_01.bvh", "other/bandai_namco/dataset-1_walk_normal_001.bvh"):
        c2 = load(rel)
        k = max(3, int(round(0.1 * c2.n_frames)))
        for objective in ("max", "sse") if c2.n_frames < 300 else ("max",):
            w, c, p = best_time(
                lambda c2=c2, k=k, o=objective: position_optimal.position_path(c2, max_keys=k, objective=o), 1
            )
            counts.append(
                (
                    f"{Path(rel).name} ({c2.n_frames} frames), every count to {k}, {objective}",
                    w,
                    c,
                    f"exact={p.exact}, {p.segments_costed} segments costed",
                )
            )
    if args.long:
        k = int(round(0.1 * clip.n_frames))
        w, c, p = best_time(lambda: position_optimal.position_path(model, max_keys=k, max_segment=80), 1)
        ex = np.nonzero(p.exact_counts)[0]
        counts.append(
            (
                f"13_29 ({clip.n_frames} frames), every count to {k}, max, segments <= 80",
                w,
                c,
                f"certified exact for {ex.size} counts" + (f" (from {ex.min()})" if ex.size else ""),
            )
        )

    lines = [
        f"position-space optimum on 13_29.bvh: {clip.n_frames} frames x {clip.positions.shape[1]} joints",
        f"{platform.machine()}, {os.cpu_count()} cores (shared), numpy {np.__version__}, numba {numba.__version__}; "
        f"best of {REPEATS} warm runs",
        "",
        f"{'what':<58}{'wall s':>8}{'cpu s':>8}{'x wall':>8}{'x cpu':>7}  notes",
        "-" * 120,
    ]
    for what, w, c, rw, rc, note in rows:
        lines.append(f"{what:<58}{w:>8.3f}{c:>8.3f}{rw:>8.1f}{rc:>7.1f}  {note}")
    lines.append("")
    lines.append("peak memory (fresh process, RSS growth during the call / process peak):")
    for w, m in mem.items():
        lines.append(f"  {w:<12} {m['growth_mib']:7.1f} MiB / {m['peak_mib']:.0f} MiB")
    lines.append("")
    lines.append("count programme (one pass, every count from 2):")
    for what, w, c, note in counts:
        lines.append(f"  {what:<78}{w:>8.2f} s wall {c:>8.2f} s cpu  {note}")
    text = "\n".join(lines) + "\n"
    print(text)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "position_optimum.txt").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
