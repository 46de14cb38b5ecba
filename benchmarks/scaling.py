"""How the commands scale with the frames: time and peak memory on 4,592 / 20,000 / 100,000 frames.

Each command runs as a fresh ``python -m keyposes`` subprocess under ``/usr/bin/time -v``
(wall seconds and peak resident memory), so the script measures what a user sees and keeps
working whatever shape the CLI's code takes. For every command the ratio of each step up to
the next is set against the frames ratio: ``time ratio / frames ratio`` is 1 for linear cost,
below 1 where fixed costs (interpreter start, imports) still weigh.

Goals (issue 13): every ratio within 1.3x of linear, every run under 4 GB, and the
100,000-frame uniform extract under 5x its 20,000-frame time.

    python benchmarks/scaling.py [--clips A B C] [--optional] [--timeout S] [--out benchmarks/results/scaling.txt]

The default clips are CMU 13_29 and its motion repeated to 20,000 and 100,000 frames
(``/tmp/long_20000.bvh``, ``/tmp/long_100000.bvh``; :func:`make_long` writes them if absent).
``--optional`` adds the optimal programmes (a count at 4 %, exact and with ``--max-segment 240``,
and the exact cm fewest keys at 5 cm), with ``--timeout`` seconds each; a run that times out is
reported as such (see ``docs/scaling.md`` for why the exact count at a fixed rate is quadratic).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CMU = REPO.parent / "shared" / "data" / "cmu" / "13_29.bvh"
LONG = {20_000: Path("/tmp/long_20000.bvh"), 100_000: Path("/tmp/long_100000.bvh")}

COMMANDS = {
    "extract uniform": ["extract", "{clip}", "--method", "uniform", "--rate", "0.04"],
    "extract pca": ["extract", "{clip}", "--embedding", "pca"],
    "compare (no t-SNE)": ["compare", "{clip}", "--methods", "uniform,greedy,saliency,quaternion", "--rate", "0.04"],
}
OPTIONAL = {
    "extract optimal --rate 0.04": ["extract", "{clip}", "--method", "optimal", "--rate", "0.04"],
    "extract optimal --rate 0.04 --max-seg 240": [
        "extract",
        "{clip}",
        "--method",
        "optimal",
        "--rate",
        "0.04",
        "--max-segment",
        "240",
    ],
    "extract optimal --max-error 5 (cm)": ["extract", "{clip}", "--method", "optimal", "--max-error", "5"],
}


def make_long(source: Path, n_frames: int, out: Path) -> None:
    """``source``'s motion frames (after its first, reference frame) repeated to ``n_frames``."""
    text = source.read_text()
    head, _, body = text.partition("MOTION")
    lines = body.strip().splitlines()
    frame_time = next(ln for ln in lines if ln.startswith("Frame Time"))
    rows = [ln for ln in lines if ln and not ln.startswith(("Frames", "Frame Time"))][1:]
    reps = [rows[i % len(rows)] for i in range(n_frames)]
    out.write_text(head + "MOTION\n" + f"Frames: {n_frames}\n{frame_time}\n" + "\n".join(reps) + "\n")


def run(cmd: list[str], timeout: float) -> dict:
    """Wall seconds, peak RSS (MB) and frames used of one CLI run (``None`` values on time-out)."""
    with tempfile.TemporaryDirectory() as tmp:
        full = ["/usr/bin/time", "-v", sys.executable, "-m", "keyposes", *cmd, "--quiet", "--json"]
        env = dict(os.environ)
        env.setdefault("PYTHONPATH", str(REPO / "src"))
        try:
            p = subprocess.run(full, capture_output=True, text=True, timeout=timeout, cwd=tmp, env=env)
        except subprocess.TimeoutExpired:
            return {"seconds": None, "mb": None, "frames": None, "status": f"timed out after {timeout:.0f} s"}
    if p.returncode != 0:
        return {"seconds": None, "mb": None, "frames": None, "status": f"exit {p.returncode}: {p.stderr[-300:]}"}
    wall = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", p.stderr)
    assert wall is not None, p.stderr
    h, m, s = wall.groups()
    seconds = (int(h) if h else 0) * 3600 + int(m) * 60 + float(s)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr)
    assert rss is not None, p.stderr
    rec = json.loads(p.stdout)
    if "frames_used" not in rec:  # compare: one record per clip
        rec = rec["clips"][0]
    used = rec["frames_used"]
    return {"seconds": seconds, "mb": int(rss.group(1)) / 1024, "frames": used[1] - used[0] + 1, "status": "ok"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", nargs=3, type=Path, default=None)
    ap.add_argument("--optional", action="store_true", help="also the optimal programme and the cm budget")
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    clips = args.clips or [CMU, LONG[20_000], LONG[100_000]]
    for n, path in LONG.items():
        if path in clips and not path.exists():
            make_long(CMU, n, path)
    commands = dict(COMMANDS) | (OPTIONAL if args.optional else {})
    results: dict[str, list[dict]] = {}
    for name, template in commands.items():
        results[name] = []
        for clip in clips:
            r = run([str(clip) if a == "{clip}" else a for a in template], args.timeout)
            results[name].append(r)
            print(name, clip.name, r, flush=True)

    lines = [
        "benchmarks/scaling.py: each command a fresh `python -m keyposes ... --quiet --json` under /usr/bin/time -v",
        f"python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores (shared); clips: "
        + ", ".join(c.name for c in clips),
        "",
        f"{'command':<44}{'frames':>8}{'seconds':>9}{'peak MB':>9}{'x frames':>10}{'x time':>8}{'/linear':>9}",
    ]
    verdicts = []
    for name, rows in results.items():
        prev = None
        for r in rows:
            if r["status"] != "ok":
                lines.append(f"{name:<44}{'':>8}{r['status']}")
                prev = None
                continue
            cols = f"{name:<44}{r['frames']:>8}{r['seconds']:>9.2f}{r['mb']:>9.0f}"
            if prev is not None:
                fr, tr = r["frames"] / prev["frames"], r["seconds"] / prev["seconds"]
                cols += f"{fr:>10.2f}{tr:>8.2f}{tr / fr:>9.2f}"
                verdicts.append((name, prev["frames"], r["frames"], tr / fr))
            lines.append(cols)
            prev = r
    lines.append("")
    ok_linear = [v for v in verdicts if v[3] <= 1.3]
    lines.append(
        f"goal: every step within 1.3x of linear: {len(ok_linear)} of {len(verdicts)} steps"
        + (
            ""
            if len(ok_linear) == len(verdicts)
            else " (not met: " + ", ".join(f"{n} {a}->{b} {x:.2f}" for n, a, b, x in verdicts if x > 1.3) + ")"
        )
    )
    mbs = [r["mb"] for rows in results.values() for r in rows if r["status"] == "ok"]
    lines.append(f"goal: every run under 4 GB: largest {max(mbs):.0f} MB" + ("" if max(mbs) < 4096 else " (not met)"))
    uni = results["extract uniform"]
    if all(r["status"] == "ok" for r in uni[1:]):
        x = uni[2]["seconds"] / uni[1]["seconds"]
        lines.append(
            f"goal: 100,000-frame uniform extract under 5x its 20,000-frame time: {x:.2f}x"
            + ("" if x < 5 else " (not met)")
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
