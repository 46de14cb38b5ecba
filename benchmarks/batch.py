"""Throughput of ``keyposes batch``: clips per minute and frames per second, one process
against supervised worker processes and a local Dask cluster, in one session.

    python benchmarks/batch.py [--jobs 2] [--repeat 15] [--methods uniform,greedy]
                               [--out benchmarks/results/batch.txt]

Every clip in ``../shared/data`` (BVH, ASF/AMC and C3D: 14 clips) is linked ``--repeat``
times into a temporary folder (symlinks, the ``.asf`` skeletons beside their ``.amc``), so
the run sees at least 200 clips. Each method runs (at ``--rate 0.04``) in this process (the
reference), on one supervised worker (what ``keyposes batch`` does by default), on
``--jobs`` workers, and on a Dask ``LocalCluster`` of ``--jobs`` single-threaded workers;
the timed run includes starting the workers (and the cluster), as a user's run does. The
records of every executor are compared: the keys must be identical.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
SUFFIXES = (".bvh", ".c3d", ".amc", ".asf")


def link_database(dest: Path, repeat: int) -> list[Path]:
    """``repeat`` copies (as symlinks) of every clip of ``DATA`` under ``dest``; the clips."""
    sources = sorted(p for p in DATA.rglob("*") if p.suffix.lower() in SUFFIXES and p.is_file())
    clips = []
    for k in range(repeat):
        for src in sources:
            link = dest / f"copy{k:03d}" / src.relative_to(DATA)
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(src)
            if src.suffix.lower() != ".asf":
                clips.append(link)
    return clips


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--methods", default="uniform,greedy")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    from keyposes import Budget, Settings
    from keyposes.batch import run_batch
    from keyposes.batch.summary import read_ledger

    executors = (
        ("this process (reference)", {"in_process": True}),
        ("1 supervised worker", {"jobs": 1}),
        (f"{args.jobs} supervised workers", {"jobs": args.jobs}),
        (f"Dask LocalCluster, {args.jobs} workers", {"jobs": args.jobs, "scheduler": "local"}),
    )
    lines = []
    all_same = True
    with tempfile.TemporaryDirectory() as tmp:
        clips = link_database(Path(tmp) / "db", args.repeat)
        lines.append(
            f"benchmarks/batch.py: {len(clips)} clips ({len(clips) // args.repeat} clips of ../shared/data "
            f"x {args.repeat}), rate 0.04; {os.cpu_count()} cores (shared machine)"
        )
        for method in args.methods.split(","):
            settings = Settings(method=method, budget=Budget(key_rate=0.04))
            lines += [
                "",
                f"method {method}",
                f"{'executor':<34}{'seconds':>9}{'clips/min':>11}{'frames/s':>10}{'speed-up':>10}",
            ]
            ref_keys = None
            ref_t = None
            for label, kw in executors:
                out = Path(tmp) / f"out_{method}_{label.split()[0]}_{len(lines)}"
                t0 = time.perf_counter()
                run = run_batch([Path(tmp) / "db"], settings, out, **kw)
                t = time.perf_counter() - t0
                recs = list(read_ledger(out / "records.jsonl"))
                keys = {r["source"]: r.get("keys") for r in recs}
                frames = run.summary["n_frames"]
                bad = run.summary["n_failed"]
                if ref_keys is None:
                    ref_keys, ref_t = keys, t
                same = keys == ref_keys
                all_same &= same and not bad
                lines.append(
                    f"{label:<34}{t:>9.1f}{60 * len(clips) / t:>11.0f}{frames / t:>10.0f}{ref_t / t:>10.2f}"
                    + ("" if same else "  KEYS DIFFER")
                    + (f"  {bad} FAILED" if bad else "")
                )
                print(lines[-1], flush=True)
    lines += ["", f"identical keys from every executor: {all_same}"]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text)
    return 0 if all_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
