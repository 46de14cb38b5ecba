"""Read every motion file under folders through the CLI (info, extract --method uniform, convert).

Run: ``python benchmarks/corpus.py FOLDER [FOLDER ...] [--origins ORIGINS.tsv] [--out table.md]``.

Each BVH, C3D and AMC file (whose ``.asf`` the CLI finds beside it) is put through
``keyposes info``, ``keyposes extract --method uniform --rate 0.04`` and ``keyposes convert`` as
subprocesses, so the script measures what a user gets and survives changes to the Python API.
Each step gets a time limit. The table gives, per file: format, frames, joints or markers,
the length unit and height the reader settled on, how position channels were read, and each
command's outcome (``ok``, ``warn`` when it printed a warning, ``refused`` with exit 1 and a
one-line error (exit 2 is noted), ``n/a`` where a command does not apply, e.g. converting marker data, or
``FAIL`` for anything else: a traceback, a signal, a time-out). The facts come from
``keyposes.io.read`` in a child process too.

``--origins`` names a tab-separated file (``file, repo, commit, path``: file relative to the
folder) that the table quotes for each file's origin.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SUFFIXES = (".bvh", ".c3d", ".amc")

FACTS = r"""
import json, sys, warnings
warnings.simplefilter("ignore")
from keyposes.io import read
m = read(sys.argv[1])
d = m.meta.get("length_unit_detection") or {}
pc = m.meta.get("position_channels") or {}
print(json.dumps({
    "format": m.format, "frames": m.n_frames,
    "size": (f"{m.skeleton.n_joints} joints" if m.skeleton is not None else f"{m.n_markers} markers"),
    "unit": m.length_unit, "height_cm": d.get("height_cm"), "confidence": d.get("confidence"),
    "positions": pc.get("reading", ""),
}))
"""


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO / "src"), env.get("PYTHONPATH")]))
    return env


def _run(args, timeout: float) -> tuple[str, str]:
    """(outcome, note) of one CLI command."""
    t0 = time.monotonic()
    try:
        p = subprocess.run(
            [sys.executable, "-m", "keyposes", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=_env(),
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return "FAIL", f"time-out after {timeout:g} s"
    err = p.stderr.strip()
    last = err.splitlines()[-1] if err else ""
    if p.returncode == 0:
        warned = "warning" in err.lower() or "Warning" in err
        return ("warn" if warned else "ok"), (last[:160] if warned else f"{time.monotonic() - t0:.1f} s")
    if p.returncode in (1, 2) and "Traceback" not in err:
        return "refused", (f"exit {p.returncode}: " if p.returncode != 1 else "") + last[:160]
    return "FAIL", f"exit {p.returncode}: {last[:160]}"


def survey(path: Path, timeout: float) -> dict:
    row: dict = {"file": str(path)}
    p = subprocess.run(
        [sys.executable, "-c", FACTS, str(path)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=_env(),
        stdin=subprocess.DEVNULL,
    )
    if p.returncode == 0:
        row.update(json.loads(p.stdout))
    else:
        err = p.stderr.strip().splitlines()
        row.update({"format": path.suffix[1:].lower(), "read_error": err[-1][:160] if err else f"exit {p.returncode}"})
    with tempfile.TemporaryDirectory(prefix="keyposes-corpus-") as tmp:
        row["info"] = _run(["info", str(path)], timeout)
        row["extract"] = _run(
            ["extract", str(path), "--method", "uniform", "--rate", "0.04", "--quiet", "--out", tmp], timeout
        )
        if path.suffix.lower() == ".c3d":
            row["convert"] = ("n/a", "marker data has no skeleton to write as BVH")
        else:
            row["convert"] = _run(["convert", str(path), "-o", str(Path(tmp) / "out.bvh")], timeout)
    return row


def table(rows, origins: dict) -> str:
    """Markdown: one row per file, named by its origin where ``origins`` knows it."""
    head = (
        "| file (origin) | format | frames | size | unit (height cm, confidence) | positions | info | extract "
        "| convert | note |"
    )
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        name = origins.get(r["rel"], f"`{r['rel']}`")
        unit = ""
        if r.get("unit"):
            h = r.get("height_cm")
            unit = f"{r['unit']} ({h:.0f}, {r.get('confidence')})" if h is not None else r["unit"]
        notes = [r[k][1] for k in ("info", "extract", "convert") if r[k][0] in ("refused", "FAIL", "warn")]
        note = r.get("read_error") or (notes[0] if notes else "")
        # The message without its path (the row names the file) and cut to a table cell.
        note = note.replace(r["file"] + ":", "line ").replace(r["file"], "")
        note = note.replace("keyposes.errors.FormatError: ", "")
        note = note.replace("keyposes: error: ", "").replace("keyposes: warning: ", "warning: ")
        note = (note[:110] + "...") if len(note) > 110 else note
        out.append(
            f"| {name} | {r.get('format', '')} | {r.get('frames', '')} | {r.get('size', '')} | "
            f"{unit} | {r.get('positions', '')} | {r['info'][0]} | {r['extract'][0]} | {r['convert'][0]} | "
            f"{note.replace('|', '/')} |"
        )
    return "\n".join(out) + "\n"


def summary(rows) -> str:
    counts: dict = {}
    for r in rows:
        for step in ("info", "extract", "convert"):
            key = (step, r[step][0])
            counts[key] = counts.get(key, 0) + 1
    parts = []
    for step in ("info", "extract", "convert"):
        parts.append(f"{step}: " + ", ".join(f"{n} {o}" for (s, o), n in sorted(counts.items()) if s == step))
    return f"{len(rows)} files; " + "; ".join(parts) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument(
        "--origins",
        type=Path,
        action="append",
        default=[],
        help="TSV of file, repo, commit, path (file relative to its folder)",
    )
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per command")
    parser.add_argument("--out", type=Path, help="write the Markdown table here (and JSON beside it)")
    parser.add_argument("--from-json", type=Path, help="rebuild the table from a previous run's JSON")
    args = parser.parse_args(argv)
    origins: dict = {}
    for tsv in args.origins:
        with open(tsv, newline="") as fh:
            for rec in csv.DictReader(fh, delimiter="\t"):
                origins[rec["file"]] = f"{rec['repo']} @ {rec['commit']}: `{rec['path']}`"
    rows = json.loads(args.from_json.read_text()) if args.from_json else []
    for folder in [] if args.from_json else args.folders:
        for path in sorted(p for p in folder.rglob("*") if p.suffix.lower() in SUFFIXES and p.is_file()):
            row = survey(path, args.timeout)
            row["rel"] = str(path.relative_to(folder))
            rows.append(row)
            print(
                f"{row['rel']}: info {row['info'][0]}, extract {row['extract'][0]}, convert {row['convert'][0]}",
                file=sys.stderr,
            )
    text = table(rows, origins) + "\n" + summary(rows)
    print(text, end="")
    if args.out:
        args.out.write_text(text)
        args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
