"""What the readers' size limits cost: hostile wide skeletons and marker sets against a real clip.

Usage::

    PYTHONPATH=src python benchmarks/reader_limits.py [--out benchmarks/results/reader_limits.txt]

Measures CPU seconds (``time.process_time``, best of 3) of ``keyposes.io.read`` on

- the bundled CMU clip (the reference: a real file, almost all motion lines);
- BVH files of N sibling joints, one frame (almost all hierarchy), at and past
  ``MAX_JOINTS`` (the one past is refused at its line);
- an ASF of ``MAX_JOINTS`` bones in one chain of siblings, with a two-frame AMC;
- C3D files of 4,000 and 65,535 markers all labelled ``A`` (the renaming that was
  quadratic), 2 frames.

and prints each as microseconds per kilobyte and as a ratio to the reference, so that
the figures compare within one run of a shared machine.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))


def wide_bvh(n_joints: int) -> str:
    parts = [
        "HIERARCHY",
        "ROOT r",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for i in range(n_joints - 1):
        parts += [
            f"JOINT j{i}",
            "{",
            "OFFSET 0 1 0",
            "CHANNELS 3 Zrotation Xrotation Yrotation",
            "End Site",
            "{",
            "OFFSET 0 1 0",
            "}",
            "}",
        ]
    parts += ["}", "MOTION", "Frames: 1", "Frame Time: 0.01", " ".join(["0"] * (6 + 3 * (n_joints - 1)))]
    return "\n".join(parts) + "\n"


def wide_asf(n_bones: int) -> tuple[str, str]:
    bones = "".join(
        f"begin\nid {i}\nname b{i}\ndirection 0 1 0\nlength 1\naxis 0 0 0 XYZ\ndof rx ry rz\nend\n"
        for i in range(n_bones)
    )
    asf = (
        ":units\n length 0.45\n angle deg\n:root\n order TX TY TZ RX RY RZ\n axis XYZ\n position 0 0 0\n"
        f" orientation 0 0 0\n:bonedata\n{bones}:hierarchy\nbegin\nroot "
        + " ".join(f"b{i}" for i in range(n_bones))
        + "\nend\n"
    )
    frame = "root 0 0 0 0 0 0\n" + "".join(f"b{i} 1 2 3\n" for i in range(n_bones))
    return asf, f":DEGREES\n1\n{frame}2\n{frame}"


def cpu(fn, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    from c3d_bytes import build_c3d, param

    from keyposes.errors import FormatError
    from keyposes.io import read
    from keyposes.io._text import MAX_JOINTS
    from keyposes.io.c3d import MAX_MARKERS
    from keyposes.sample import sample_path

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="keyposes-limits-"))
    rows: list[tuple[str, int, float, str]] = []

    def measure(name: str, path: Path, **kw) -> None:
        outcome = "read"

        def go():
            nonlocal outcome
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    read(path, **kw)
            except FormatError as exc:
                outcome = "refused: " + str(exc).split(": ", 1)[1][:60]

        rows.append((name, path.stat().st_size + sum(Path(v).stat().st_size for v in kw.values()), cpu(go), outcome))

    measure("CMU 02_01 (reference)", sample_path())
    for n in (1000, MAX_JOINTS, MAX_JOINTS + 1):
        p = tmp / f"wide{n}.bvh"
        p.write_text(wide_bvh(n))
        measure(f"BVH {n} sibling joints", p)
    asf, amc = wide_asf(MAX_JOINTS)
    (tmp / "w.asf").write_text(asf)
    (tmp / "w.amc").write_text(amc)
    measure(f"ASF {MAX_JOINTS} bones + 2-frame AMC", tmp / "w.amc", asf=str(tmp / "w.asf"))
    for n in (4000, MAX_MARKERS):
        p = tmp / f"labels{n}.c3d"
        pts = np.random.default_rng(0).uniform(10, 500, size=(2, n, 3))
        # 255 labels a record at most: LABELS, then LABELS2, LABELS3, ... as capture systems write them
        more = b"".join(
            param(f"LABELS{k}", 1, ["A"] * min(255, n - 255 * (k - 1)), "intel") for k in range(2, (n + 254) // 255 + 1)
        )
        p.write_bytes(build_c3d(pts, labels=["A"] * min(n, 255), extra_params=more, used=n if n < 32768 else n - 65536))
        measure(f"C3D {n} markers labelled 'A'", p)

    ref = rows[0][2] / rows[0][1]
    lines = [
        "keyposes reader limits: CPU seconds (best of 3) of keyposes.io.read; shared 2-core machine,",
        f"MAX_JOINTS {MAX_JOINTS}, MAX_MARKERS {MAX_MARKERS}",
        "",
        "| file | bytes | CPU s | us per KB | per byte vs reference | outcome |",
        "|---|---|---|---|---|---|",
    ]
    for name, size, seconds, outcome in rows:
        lines.append(
            f"| {name} | {size:,} | {seconds:.3f} | {1e9 * seconds / size:.1f} | "
            f"{seconds / size / ref:.1f}x | {outcome} |"
        )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
