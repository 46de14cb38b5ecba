"""Time the selectors on CMU 13_29 (4592 frames x 96 channels) and the optimal DP's memory.

Run: ``.venv/bin/python benchmarks/selector_speed.py [path/to/13_29.bvh]``. Prints a table and
writes it to ``benchmarks/results/selectors.txt``. Times are wall-clock seconds, the best of
``REPEATS`` warm runs (numba compiled and cached beforehand, its compile time listed apart).
Peak memory of the optimal pass is measured in a fresh process (its peak RSS less the RSS
before the call), since numba's allocations are invisible to tracemalloc.
"""

from __future__ import annotations

import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numba
import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent.parent / "shared" / "data" / "cmu" / "13_29.bvh"
REPEATS = 3


def load(path):
    from keyposes import features, io

    return features.make_clip(io.read(path))


def best_time(fn, repeats=REPEATS):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


@numba.njit(cache=True)
def _naive_layers(table, n_layers):
    """The plain programme: every (k, j, i), costs looked up in a full table."""
    n = table.shape[0]
    prev = np.full(n, np.inf)
    prev[0] = 0.0
    cur = np.empty(n)
    for k in range(2, n_layers + 2):
        cur[:] = np.inf
        for j in range(k - 1, n):
            best = np.inf
            for i in range(k - 2, j):
                v = prev[i] + table[j, i]
                best = min(best, v)
            cur[j] = best
        prev, cur = cur, prev
    return prev[n - 1]


def memory_child(npy, max_keys):
    """Run in a fresh process: print peak RSS (MiB) before and after one optimal pass.

    The channels come from a .npy file so that reading the BVH does not set the peak. No
    warm-up call: loading numba's cache counts in the growth, which makes it an upper bound.
    """
    from keyposes.selection.optimal import channels as optimal

    X = np.load(npy)
    before = _peak_rss_mib()
    optimal.optimal_path(X, max_keys=max_keys)
    print(f"{before:.1f} {_peak_rss_mib():.1f}")


def _peak_rss_mib():
    """This process's peak RSS. VmHWM, not getrusage: Linux carries ru_maxrss over from the
    parent across fork + exec, so a child would report the benchmark's own peak."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(path=DEFAULT):
    import keyposes as kp
    from keyposes.selection.optimal import channels as optimal
    from keyposes.selection.optimal.reference import objective_value

    def keys(name, clip, n_keys):
        return kp.select(kp.inputs_for(clip, name), name, kp.Budget(n_keys=n_keys))

    clip = load(path)
    X = clip.channels
    n = clip.n_frames
    k4 = round(0.04 * n)
    k10 = round(0.10 * n)
    rows = []

    compile_times = {}
    for name in ("uniform", "saliency", "quaternion", "greedy"):
        t = time.perf_counter()
        keys(name, clip, k4)
        compile_times[name] = time.perf_counter() - t
    t = time.perf_counter()
    optimal.optimal_path(X[:300], max_keys=30)
    compile_times["optimal"] = time.perf_counter() - t

    for name in ("uniform", "saliency", "quaternion", "greedy", "optimal"):
        sec, picked = best_time(partial(keys, name, clip, k4))
        sse = objective_value(X, picked)
        rows.append((f"{name}, {k4} keys (4%)", sec, f"SSE {sse:.4g}"))

    sec, path_all = best_time(lambda: optimal.optimal_path(X, max_keys=k10))
    rows.append((f"optimal sse, every count 2..{k10} (10%)", sec, f"SSE at {k4}: {path_all.errors[k4]:.4g}"))
    sec_nt, path_nt = best_time(lambda: optimal.optimal_path(X, max_keys=k10, table_bytes=0), repeats=1)
    same = np.allclose(path_nt.errors[2:], path_all.errors[2:], rtol=1e-9)
    rows.append(("  same without the cost table (bound path)", sec_nt, f"same optimum: {same}"))

    # the plain O(K N^2) programme on the same table, a few layers timed and extrapolated
    from keyposes.selection.optimal import _channel_kernels

    sums = _channel_kernels._prefix_sums(X)
    table_sec, table = best_time(partial(_channel_kernels._sse_table, sums, 0), repeats=1)
    _naive_layers(table[:50, :50], 3)
    n_timed = 20
    naive_sec, _ = best_time(partial(_naive_layers, table, n_timed), repeats=1)
    naive_total = table_sec + naive_sec * (k10 - 1) / n_timed
    rows.append(
        (
            f"naive DP, every count to {k10} (EXTRAPOLATED from {n_timed} layers)",
            naive_total,
            f"table {table_sec:.2f} s + {naive_sec / n_timed * 1e3:.1f} ms/layer",
        )
    )
    del table

    with tempfile.TemporaryDirectory() as tmp:
        npy = Path(tmp) / "channels.npy"
        np.save(npy, X)
        out = subprocess.run(
            [sys.executable, __file__, "--memory-child", str(npy), str(k10)], capture_output=True, text=True, check=True
        ).stdout.split()
    before, after = float(out[0]), float(out[1])
    rows.append(
        (
            f"optimal sse to {k10}: peak memory (RSS growth)",
            None,
            f"{after - before:.0f} MiB (process peak {after:.0f} MiB, {before:.0f} before the call)",
        )
    )

    lines = [
        f"selectors on {Path(path).name}: {n} frames x {X.shape[1]} channels",
        (
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, numpy {np.__version__}, "
            f"numba {numba.__version__}; best of {REPEATS} warm runs, wall-clock"
        ),
        "",
        f"{'what':<62} {'seconds':>8}  notes",
        "-" * 100,
    ]
    for what, sec, note in rows:
        s = f"{sec:8.3f}" if sec is not None else f"{'':8}"
        lines.append(f"{what:<62} {s}  {note}")
    lines += [
        "",
        "first call (numba compile or cache load), seconds: "
        + ", ".join(f"{k} {v:.2f}" for k, v in compile_times.items()),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "selectors.txt").write_text(text)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--memory-child":
        memory_child(sys.argv[2], int(sys.argv[3]))
    else:
        main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT)
