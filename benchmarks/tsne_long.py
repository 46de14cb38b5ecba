"""The paper's method on long takes in bounded time, measured against the full t-SNE run.

For every CMU clip in ``../shared/data/cmu``: the paper's method (characteristic curves of
the paper's t-SNE, its own key count) with the full run, with every k-th frame embedded and
the rest placed (:func:`keyposes.embedding.subsample.embed_subsampled`, k = 2, 4), and with a
faster schedule (500 iterations instead of 1000, the exaggeration and momentum switches
kept). Reported: the time, the key count, how many of the full run's keys have a key of the
variant within +-6 and +-12 frames (the full run with another seed shows how much the method
moves by itself) (0.05 s and 0.1 s at 120 fps), the MAE and the joint
errors in cm, and how well the progress estimate (the rate over the first 10 iterations)
predicted the full run's optimisation time.

    python benchmarks/tsne_long.py [--clips A.bvh B.bvh ...] [--out benchmarks/results/tsne_long.txt]

Times are wall seconds on a shared machine: compare them within a row, as ratios.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "cmu"


def overlap(reference: np.ndarray, keys: np.ndarray, tol: int) -> float:
    """Fraction of ``reference`` keys with a key of ``keys`` within ``tol`` frames."""
    keys = np.sort(keys)
    i = np.clip(np.searchsorted(keys, reference), 1, len(keys) - 1)
    near = np.minimum(np.abs(keys[i] - reference), np.abs(keys[i - 1] - reference))
    return float(np.mean(near <= tol))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", nargs="*", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument(
        "--variants", default=None, help="comma-separated subset of the variants (the first is the reference)"
    )
    args = ap.parse_args(argv)

    from keyposes.embedding.progress import TsneProgress
    from keyposes.embedding.subsample import embed_subsampled
    from keyposes.features import make_clip
    from keyposes.io import read
    from keyposes.pipeline import evaluate
    from keyposes.selection.curves import select_from_embedding

    clips = args.clips or sorted(DATA.glob("*.bvh"))
    # "seed 1" is the full run with another seed: how far the method moves by itself, the
    # yardstick for the other rows' overlaps
    variants = [
        ("full", 1, {}),
        ("seed 1", 1, {"random_state": 1}),
        ("stride 2", 2, {}),
        ("stride 4", 4, {}),
        ("500 iterations", 1, {"max_iter": 500}),
    ]
    if args.variants:
        wanted = args.variants.split(",")
        variants = [v for v in variants if v[0] in wanted]
    lines = [
        "benchmarks/tsne_long.py: the paper's method (curves on t-SNE, its own count), variants against the full run",
        f"python {platform.python_version()}, {platform.machine()}; keys within +-6 / +-12 frames of the full run's",
        "",
        f"{'clip':<8}{'frames':>7} {'variant':<15}{'s':>7}{'x full':>7}{'keys':>6}{'+-6':>6}{'+-12':>6}"
        f"{'MAE':>8}{'cm mean':>9}{'cm max':>8}",
    ]
    estimates = []
    for path in clips:
        clip = make_clip(read(path))
        X = clip.feature_matrix("channels")
        ref_keys = None
        t_full = 1.0
        for name, stride, opts in variants:
            prog = TsneProgress(path.name, enabled=False)
            t0 = time.perf_counter()
            opts = {"random_state": 0, **opts}
            Y = embed_subsampled(X, stride=stride, progress=prog, **opts)
            seconds = time.perf_counter() - t0
            keys = select_from_embedding(Y, fps=clip.fps)
            ev = evaluate(clip, keys)
            e = ev.errors
            if ref_keys is None:
                ref_keys, t_full = keys, seconds
                if prog.estimate is not None and prog.finished_after:
                    estimates.append((path.stem, prog.estimate, prog.finished_after))
            lines.append(
                f"{path.stem:<8}{clip.n_frames:>7} {name:<15}{seconds:>7.1f}{seconds / t_full:>7.2f}{len(keys):>6}"
                f"{overlap(ref_keys, keys, 6):>6.0%}{overlap(ref_keys, keys, 12):>6.0%}"
                f"{e['mae']:>8.3f}{e['position_mean_cm']:>9.2f}{e['position_max_cm']:>8.1f}"
            )
            print(lines[-1], flush=True)
    lines += [
        "",
        "progress estimate of the full run (rate over the first 10 iterations) against the actual time:",
        f"{'clip':<8}{'expected s':>11}{'actual s':>10}{'actual/expected':>16}",
    ]
    for stem, est, act in estimates:
        lines.append(f"{stem:<8}{est:>11.1f}{act:>10.1f}{act / est:>16.2f}")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
