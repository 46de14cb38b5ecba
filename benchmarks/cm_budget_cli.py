"""The exact cm budget as a user runs it: ``keyposes extract`` in a fresh process, against
``--method uniform --keys 200`` on the same clip in the same run (issue 9's speed target).

    python benchmarks/cm_budget_cli.py [CLIP] [--repeat 3] [--out benchmarks/results/cm_budget_cli.txt]

Each command runs ``--repeat`` times, interleaved; the best wall time and the peak resident
memory (``/usr/bin/time -f %M``) of each are reported, with the ratio to uniform's best.
"""

from __future__ import annotations

import argparse
import platform
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CLIP = REPO.parent / "shared" / "data" / "cmu" / "13_29.bvh"
COMMANDS = {
    "uniform, 200 keys": ["--method", "uniform", "--keys", "200"],
    "optimal, fewest keys at 1 cm (max)": ["--method", "optimal", "--max-error", "1"],
    "optimal, fewest keys at 2 cm (max)": ["--method", "optimal", "--max-error", "2"],
}


def run(clip: Path, args: list[str]) -> tuple[float, int, str]:
    """Wall seconds, peak RSS (KiB) and the summary line of one ``keyposes extract``."""
    cmd = [sys.executable, "-m", "keyposes", "extract", str(clip), *args, "--quiet"]
    timer = shutil.which("time") or "/usr/bin/time"
    with open("/tmp/kp_cm_budget_mem.txt", "w"):
        pass
    t0 = time.perf_counter()
    out = subprocess.run(
        [timer, "-f", "%M", "-o", "/tmp/kp_cm_budget_mem.txt", *cmd], capture_output=True, text=True, check=True
    )
    seconds = time.perf_counter() - t0
    return seconds, int(Path("/tmp/kp_cm_budget_mem.txt").read_text().split()[-1]), out.stdout.splitlines()[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("clip", nargs="?", default=str(DEFAULT_CLIP))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    clip = Path(a.clip)
    best: dict[str, tuple[float, int, str]] = {}
    for _ in range(a.repeat):
        for name, args in COMMANDS.items():
            r = run(clip, args)
            if name not in best or r[0] < best[name][0]:
                best[name] = (r[0], max(r[1], best.get(name, r)[1]), r[2])
    ref = best["uniform, 200 keys"][0]
    lines = [
        f"keyposes extract on {clip.name}, fresh process each, best of {a.repeat} (interleaved)",
        f"{platform.machine()}, 2 cores (shared); python {platform.python_version()}",
        "",
        f"{'command':<40}{'best s':>8}{'x uniform':>11}{'peak MiB':>10}  keys",
    ]
    for name, (s, kib, line) in best.items():
        keys = re.search(r"(\d+) keys of (\d+) frames", line)
        lines.append(f"{name:<40}{s:>8.2f}{s / ref:>11.2f}{kib / 1024:>10.0f}  {keys.group(0) if keys else '?'}")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
