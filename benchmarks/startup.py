"""Start-up cost of the command line: ``keyposes --help`` and ``keyposes info`` on the sample, as
ratios to ``python -c "import numpy"`` measured in the same run.

Run: ``python benchmarks/startup.py [--repeats 15] [--out benchmarks/results/startup.txt]``.
Each command is a fresh interpreter (``python -m keyposes ...``, the path a user runs); the
commands run in turn, interleaved (the order rotated each round), so a busy machine slows all
of them alike. Reported per command: the median CPU seconds of the child (user + system, from
``resource.getrusage(RUSAGE_CHILDREN)``) and of wall time, and both as ratios to the reference.
Also listed: whether the heavy libraries (numba, openTSNE, scikit-learn, matplotlib) were loaded.

Byte-code caches are on, as for an installed package (``PYTHONDONTWRITEBYTECODE`` is unset for
the children and their caches go to a temporary ``PYTHONPYCACHEPREFIX``, filled by one untimed
run of each command): without them every run compiles every module and measures the compiler.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "src" / "keyposes" / "data" / "02_01_walk.bvh"
HEAVY = ("numba", "openTSNE", "sklearn", "matplotlib")

COMMANDS = {
    'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
    "keyposes --help": [sys.executable, "-m", "keyposes", "--help"],
    "keyposes info <sample>": [sys.executable, "-m", "keyposes", "info", str(SAMPLE)],
    "import keyposes": [sys.executable, "-c", "import keyposes"],
}


ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _run(argv: list[str]) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def _heavy(argv: list[str]) -> list[str]:
    """The heavy libraries a command leaves loaded (the same command run once more, in a fresh
    interpreter that then lists them)."""
    if argv[1] == "-m":
        body = (
            f"sys.argv = {['keyposes', *argv[3:]]!r}\n"
            "try:\n    runpy.run_module('keyposes', run_name='__main__')\nexcept SystemExit:\n    pass\n"
        )
    else:
        body = argv[2] + "\n"
    code = f"import runpy, sys\n{body}sys.stderr.write(','.join(m for m in {HEAVY!r} if m in sys.modules) + '\\n')\n"
    err = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=ENV).stderr
    last = err.strip().splitlines()[-1] if err.strip() else ""
    return [m for m in last.split(",") if m]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--out", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)
    env_note = f"PYTHONPATH={os.environ.get('PYTHONPATH', '')}" if os.environ.get("PYTHONPATH") else ""

    ENV["PYTHONPYCACHEPREFIX"] = tempfile.mkdtemp(prefix="keyposes-startup-pycache-")
    names = list(COMMANDS)
    for argv_ in COMMANDS.values():  # warm the file cache: one untimed run each
        _run(argv_)
    cpu: dict[str, list[float]] = {n: [] for n in names}
    wall: dict[str, list[float]] = {n: [] for n in names}
    for r in range(args.repeats):
        for n in names[r % len(names) :] + names[: r % len(names)]:
            c, w = _run(COMMANDS[n])
            cpu[n].append(c)
            wall[n].append(w)
    ref = names[0]
    c0, w0 = statistics.median(cpu[ref]), statistics.median(wall[ref])
    lines = [
        '# keyposes start-up, as ratios to `python -c "import numpy"` in the same run',
        f"# {platform.python_implementation()} {platform.python_version()}, {platform.machine()}, "
        f"{os.cpu_count()} cores; a machine SHARED with other jobs (ratios, not times, are the result); "
        f"{args.repeats} interleaved runs each, medians; byte-code caches on {env_note}".rstrip(),
        "",
        f"{'command':<28} {'CPU s':>8} {'x numpy':>8} {'wall s':>8} {'x numpy':>8}  heavy libraries loaded",
    ]
    for n in names:
        c, w = statistics.median(cpu[n]), statistics.median(wall[n])
        heavy = ", ".join(_heavy(COMMANDS[n])) if n != ref else "-"
        lines.append(f"{n:<28} {c:8.3f} {c / c0:8.2f} {w:8.3f} {w / w0:8.2f}  {heavy or 'none'}")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
