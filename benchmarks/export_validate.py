"""The Khronos glTF Validator on exports of every clip in ../shared/data.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/export_validate.py [DATA_DIR]`` after
``cd tools/gltf_validator && npm ci``. Exports every BVH (and the C3D) with keys every 0.25 s,
``linear`` as ``.glb`` and ``cubic`` as ``.gltf``, validates them all and writes
``benchmarks/results/gltf_validator.txt`` (the counts of every file, and every distinct issue).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT = REPO.parent / "shared" / "data"


def main(argv=None) -> int:
    import keyposes
    from keyposes.exporters import export

    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0]) if argv else DEFAULT
    clips = sorted(data.rglob("*.bvh")) + sorted(data.rglob("*.c3d"))
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for f in clips:
            motion = keyposes.read(f)
            first = 1 if motion.reference_frame == 0 else 0
            step = max(2, int(round(motion.fps / 4)))
            keys = np.unique(np.r_[first : motion.n_frames - 1 : step, motion.n_frames - 1])
            for interp, suffix in (("linear", ".glb"), ("cubic", ".gltf")):
                out = Path(tmp) / f"{f.stem}_{interp}{suffix}"
                export(motion, keys, out, interpolation=interp)
                paths.append(out)
        proc = subprocess.run(
            ["node", str(REPO / "tools" / "validate_gltf.mjs"), *map(str, paths)], capture_output=True, text=True
        )
        reports = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    if len(reports) != len(paths):
        print(proc.stderr, file=sys.stderr)
        return 1
    lines = [
        f"Khronos glTF Validator {reports[0]['validator']} on {len(reports)} exports "
        f"({len(clips)} clips x linear .glb + cubic .gltf, keys every 0.25 s)",
        "",
        f"{'file':48s} errors warnings infos hints",
    ]
    issues: Counter = Counter()
    for r in reports:
        lines.append(f"{Path(r['file']).name:48s} {r['errors']:6d} {r['warnings']:8d} {r['infos']:5d} {r['hints']:5d}")
        issues.update((code, sev, msg) for code, sev, _, msg in r["issues"])
    total = {k: sum(r[k] for r in reports) for k in ("errors", "warnings", "infos", "hints")}
    lines += ["", f"total: {total}", "distinct issues (code, severity 0 error .. 3 hint, message: count):"]
    lines += [f"  {code} ({sev}) {msg}: {n}" for (code, sev, msg), n in sorted(issues.items())]
    text = "\n".join(lines) + "\n"
    (HERE / "results" / "gltf_validator.txt").write_text(text)
    print(text, end="")
    return 0 if total["errors"] == 0 and total["warnings"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
