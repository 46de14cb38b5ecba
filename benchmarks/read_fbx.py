"""CPU time of keyposes' FBX reading against Blender's FBX import of the same files, in one run.

Run in the Blender venv (it needs ``bpy`` and the extra ``fbx``):
``PYTHONPATH=src /work/venv-blender/bin/python benchmarks/read_fbx.py --out benchmarks/results/read_fbx.txt``
(files: ``tests/data/fbx``, ``../shared/data/fbx/made`` and, when the variable is set, the
Mixamo clips of ``$KEYPOSES_FBX_EXTERNAL``).

Both readers run ``--repeats`` times in turn (interleaved, so a busy machine slows both
alike) and the best of each is kept. Times are CPU seconds (``time.process_time``), which a
shared machine disturbs less than wall time:

* keyposes: the whole :func:`keyposes.io.read` (container check and settings in this process,
  plus the CPU the ufbx child spent loading, evaluating and baking, as it reports it). The
  child is started once (its start, about a tenth of a second of CPU for Python, NumPy and
  pufbx, is reported apart: a batch pays it once);
* Blender: ``bpy.ops.import_scene.fbx`` into an empty scene with the importer's defaults
  (the meshes, materials and lights of the file included, as a Blender user gets them), after
  bpy is loaded.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))


def files() -> list[Path]:
    out = sorted((REPO / "tests" / "data" / "fbx").glob("*.fbx"))
    out += sorted((REPO.parent / "shared" / "data" / "fbx" / "made").glob("*.fbx"))
    ext = os.environ.get("KEYPOSES_FBX_EXTERNAL")
    if ext and Path(ext).is_dir():
        out += sorted(Path(ext).glob("*.fbx"))
    seen: set[str] = set()
    return [p for p in out if not (p.name in seen or seen.add(p.name))]  # a copy in tests/data wins


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)

    import blender_fbx as bf
    import bpy
    import numpy as np

    from keyposes.io import fbx, read

    engine = fbx._engine
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    engine.close()
    t0 = time.process_time()
    read(REPO / "tests" / "data" / "fbx" / "assimp_huesitos.fbx")  # starts the child
    first_parent = time.process_time() - t0
    first_child = engine.last_cpu_s
    engine.close()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    start_cpu = (after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime) - first_child
    del first_parent

    paths = [Path(p) for p in args.paths] or files()
    rows = []
    for p in paths:
        ours, theirs = float("inf"), float("inf")
        blender_error = None
        for _ in range(args.repeats):
            t0 = time.process_time()
            m = read(p)
            ours = min(ours, time.process_time() - t0 + engine.last_cpu_s)
            if blender_error is None:
                t0 = time.process_time()
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        bf.import_fbx(p)
                    theirs = min(theirs, time.process_time() - t0)
                except RuntimeError as exc:
                    text = str(exc)
                    blender_error = (
                        "ASCII FBX not supported"
                        if "ASCII" in text
                        else "FBX before 7.1 not supported"
                        if "unsupported" in text
                        else text[:60]
                    )
        rows.append((p.name, p.stat().st_size, m, ours, theirs, blender_error))

    lines = [
        f"# keyposes FBX reading (ufbx via pufbx, in a child process) vs Blender {bpy.app.version_string} "
        f"import_scene.fbx; python {platform.python_version()}, numpy {np.__version__}; best of "
        f"{args.repeats} interleaved repeats, CPU seconds; the machine was shared with other jobs",
        f"# the child's start (Python, NumPy, pufbx imports), paid once per process: {start_cpu:.3f} s CPU",
        "",
        "| file | size (kB) | FBX | joints x frames | keyposes (s) | Blender import (s) | Blender / keyposes |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, size, m, ours, theirs, err in rows:
        version = m.meta["fbx_version"]
        kind = f"{version // 1000}.{version % 1000 // 100} {'binary' if m.meta['binary'] else 'ASCII'}"
        ratio = f"{theirs / ours:.1f}" if err is None and ours > 0 else "-"
        blender = f"{theirs:.3f}" if err is None else f"cannot read: {err}"
        lines.append(
            f"| {name} | {size / 1000:.0f} | {kind} | {m.skeleton.n_joints} x {m.n_frames} | "
            f"{ours:.3f} | {blender} | {ratio} |"
        )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
