"""Read every C3D file under a folder with keyposes and with ezc3d, and compare.

Usage::

    PYTHONPATH=src python benchmarks/c3d_corpus.py FOLDER [--out benchmarks/results/c3d_corpus.txt] [--extract]

``--extract`` adds a column: ``keyposes extract --json FILE`` (default settings) run on
every file keyposes reads, in a child process, and what it gave: a record (its keys and
largest marker error, and the markers it lists as never seen) or its exit code and
message.

keyposes reads in this process (it allocates only what the file's frames need); ezc3d
reads each file in a child process limited to 2 GB of address space and 60 s, because
it segfaults or grows without bound on some inputs (and again with
``ignore_bad_formatting=True`` where it calls a file "not standard"). For every file both read, the
marker values are compared: same frame count, same missing samples, and the largest
absolute difference over the samples present (in file units) and relative to the
largest coordinate.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def _ezc3d_child(path: str, queue) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
    try:
        import ezc3d

        try:
            c = ezc3d.c3d(path)
        except OSError as exc:
            if "not standard" not in str(exc):
                raise
            c = ezc3d.c3d(path, ignore_bad_formatting=True)  # its own lenient mode
        pts = np.asarray(c["data"]["points"], dtype=np.float64)
        res = np.asarray(c["data"]["meta_points"]["residuals"], dtype=np.float64)[0]
        queue.put(("ok", pts, res))
    except BaseException as exc:  # report any failure as data
        queue.put(("error", f"{type(exc).__name__}: {str(exc)[:80]}", None))


def read_ezc3d(path: Path):
    """(status, points (4, n_markers, n_frames) or message, residuals)."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_ezc3d_child, args=(str(path), q))
    p.start()
    try:
        out = q.get(timeout=60)
    except Exception:
        out = None
    p.join(5)
    if p.is_alive():
        p.kill()
        p.join()
        return ("timeout", "killed after 60 s", None)
    if out is None:
        return ("crash", f"exit {p.exitcode}", None)
    return out


def compare(path: Path):
    from keyposes.errors import FormatError
    from keyposes.io.c3d import read_c3d

    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            m = read_c3d(path)
            ours = f"read {m.n_frames} x {m.n_markers} {m.meta['processor']} {m.meta['storage']} {m.length_unit}"
        except FormatError as exc:
            m = None
            ours = "refused: " + exc.message
    notes += [str(w.message).split(": ", 1)[1] for w in caught]
    status, pts, res = read_ezc3d(path)
    if status != "ok":
        theirs = f"{status}: {pts}"
        diff = ""
    else:
        n_frames = pts.shape[2]
        theirs = f"read {n_frames} x {pts.shape[1]}"
        diff = ""
        if m is not None and pts.shape[1] > 0:
            xyz = np.transpose(pts[:3], (2, 1, 0))
            miss = (res.T < 0) | ~np.isfinite(xyz).all(axis=2) | (xyz == 0).all(axis=2)
            ours_xyz = m.values.reshape(m.n_frames, m.n_markers, 3)
            if xyz.shape != ours_xyz.shape:
                diff = f"shape differs {xyz.shape} vs {ours_xyz.shape}"
            else:
                ours_miss = np.isnan(ours_xyz).all(axis=2)
                same_miss = bool((miss == ours_miss).all())
                both = ~miss & ~ours_miss
                if both.any():
                    d = np.abs(xyz[both] - ours_xyz[both]).max()
                    top = np.abs(xyz[both]).max()
                    diff = f"max |diff| {d:.3g} (rel {d / top:.1g})" + ("" if same_miss else ", gaps differ")
                else:
                    diff = "no samples present" + ("" if same_miss else ", gaps differ")
    return ours, theirs, diff, notes


def extract_record(path: Path) -> str:
    """What ``keyposes extract --json`` gives on ``path``: the record's gist, or the failure."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run(
        [sys.executable, "-m", "keyposes", "extract", "--json", str(path)], capture_output=True, text=True, env=env
    )
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [""])[-1]
        return f"exit {proc.returncode}: {last[:120]}"
    try:
        rec = json.loads(proc.stdout)
    except ValueError:
        return "exit 0 but no JSON record"
    e = rec["errors"]
    unseen = rec.get("markers_never_seen", [])
    return f"record: {rec['n_keys']} keys, {e['position_max_cm']:.3g} cm max" + (
        f", {len(unseen)} never seen" if unseen else ""
    )


TWINS = [
    ("Eb015si.c3d", "Eb015pi.c3d"),
    ("Eb015sr.c3d", "Eb015pr.c3d"),
    ("sgi_int.c3d", "pc_int.c3d"),
    ("sgi_real.c3d", "pc_real.c3d"),
    ("Eb015vr.c3d", "Eb015pr.c3d"),
    ("Dec_real.c3d", "pc_real.c3d"),
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--extract", action="store_true", help="also run keyposes extract --json on each file read")
    args = ap.parse_args()
    files = sorted(p for p in args.folder.rglob("*") if p.suffix.lower() == ".c3d" and p.is_file())
    extra = " extract --json |" if args.extract else ""
    lines = [
        f"| file | keyposes | ezc3d 1.7.2 | values | warnings |{extra}",
        "|---|---|---|---|---|" + ("---|" if args.extract else ""),
    ]
    for f in files:
        ours, theirs, diff, notes = compare(f)
        row = f"| {f.relative_to(args.folder)} | {ours} | {theirs} | {diff} | {'; '.join(notes)} |"
        if args.extract:
            row += f" {extract_record(f) if ours.startswith('read') else ''} |"
        lines.append(row)
        print(lines[-1], flush=True)
    lines += ["", "Big-endian files against their Intel twins (c3d.org samples 01 and 02, same capture):", ""]
    from keyposes.io.c3d import read_c3d

    for big, little in TWINS:
        a, b = list(args.folder.rglob(big)), list(args.folder.rglob(little))
        if a and b:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                x, y = read_c3d(a[0]), read_c3d(b[0])
            same = x.values.shape == y.values.shape and np.array_equal(x.values, y.values, equal_nan=True)
            lines.append(
                f"- {big} vs {little}: {x.n_frames} x {x.n_markers}, values "
                f"{'identical (NaN gaps included)' if same else 'DIFFER'}, markers "
                f"{'identical' if x.markers == y.markers else 'differ'}"
            )
            print(lines[-1])
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
