"""Time ``keyposes extract`` against the t-SNE embedding step alone, on CMU 13_29.

Target (issue: the paper's method end to end): the whole ``keyposes extract`` with t-SNE
takes no more than 1.25x the embedding step alone (everything else is cheap next to it),
and PCA / Isomap runs take under 2 s. Measured side by side in one run, as ratios, since
these machines are shared and noisy.

    python benchmarks/extract.py [--clip PATH] [--repeats N] [--out benchmarks/results/extract.txt]

Rows:
- ``embed tsne``: :func:`keyposes.embedding.embed` on the clip's channels (the openTSNE
  optimisation with the default settings), nothing else;
- ``extract (library)``: :func:`keyposes.pipeline.extract` including reading the file;
- ``keyposes extract (CLI)``: the command in a fresh process (interpreter start, imports,
  reading, embedding, selection, errors, writing the keys JSON).
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CLIP = REPO.parent / "shared" / "data" / "cmu" / "13_29.bvh"


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clip", type=Path, default=DEFAULT_CLIP)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="also write the table to this file")
    args = ap.parse_args(argv)

    from keyposes.embedding import embed
    from keyposes.features import make_clip
    from keyposes.io import read
    from keyposes.pipeline import extract
    from keyposes.settings import Settings

    motion = read(args.clip)
    clip = make_clip(motion)
    X = clip.feature_matrix("channels")
    rows = []

    t_embed = best_of(lambda: embed(X, "tsne", random_state=0), args.repeats)
    rows.append(("embed tsne (reference)", t_embed))
    t_lib = best_of(lambda: extract(read(args.clip), Settings(embedding="tsne")), args.repeats)
    rows.append(("extract tsne (library, with reading)", t_lib))
    exe = [sys.executable, "-m", "keyposes", "extract", str(args.clip), "--quiet"]
    with tempfile.TemporaryDirectory() as tmp:
        t_cli = best_of(lambda: subprocess.run(exe + ["--out", tmp], check=True, capture_output=True), args.repeats)
    rows.append(("keyposes extract tsne (CLI, fresh process)", t_cli))
    for emb in ("pca", "isomap"):
        rows.append(
            (
                f"extract {emb} (library, with reading)",
                best_of(lambda emb=emb: extract(read(args.clip), Settings(embedding=emb)), args.repeats),
            )
        )
        with tempfile.TemporaryDirectory() as tmp:
            rows.append(
                (
                    f"keyposes extract {emb} (CLI, fresh process)",
                    best_of(
                        lambda emb=emb, tmp=tmp: subprocess.run(
                            exe + ["--embedding", emb, "--out", tmp], check=True, capture_output=True
                        ),
                        args.repeats,
                    ),
                )
            )

    lines = [
        f"benchmarks/extract.py on {args.clip.name}: {motion.n_frames} frames in the file, {clip.n_frames} used, "
        f"{X.shape[1]} channels; best of {args.repeats}",
        f"python {platform.python_version()}, {platform.machine()}, {platform.system()}",
        "",
        f"{'step':<46}{'seconds':>9}{'x embed':>9}",
    ]
    for name, t in rows:
        lines.append(f"{name:<46}{t:>9.2f}{t / t_embed:>9.2f}")
    lines += [
        "",
        f"target: extract tsne <= 1.25 x embed: library {t_lib / t_embed:.2f} x, CLI {t_cli / t_embed:.2f} x",
        "target: pca and isomap runs under 2 s: "
        + ", ".join(
            f"{name.split(' (')[0].split()[-1]} {kind} {t:.2f} s"
            for name, t in rows
            if "pca" in name or "isomap" in name
            for kind in [("CLI" if "CLI" in name else "library")]
        ),
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
