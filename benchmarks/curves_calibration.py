"""Calibration of the characteristic-curve defaults against the paper's Table 1.

Runs the default method (``keyposes.selection.curves`` defaults) on every CMU clip in
``../shared/data/cmu`` with t-SNE, PCA and Isomap embeddings and prints, per clip and
embedding, the frames used, the keys found, the compression ratio (keys / frames) and the
seconds taken (embedding + selection), beside the paper's numbers where it gives some.
For t-SNE on the shorter clips it also shows the ratio over seeds 0, 1 and 2.

Usage::

    .venv/bin/python benchmarks/curves_calibration.py [DATA_DIR] > benchmarks/results/curves_calibration.txt
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np
import openTSNE
import sklearn

from keyposes import features, io
from keyposes.embedding import EMBEDDINGS, TSNE_DEFAULTS, embed
from keyposes.selection import curves

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"

# The paper's Table 1 (frames, keys, ratio %) and the closest clip of ours. Its walk is CMU
# 02_01 exactly (343 frames); its jump (439 frames) and dance (1033) are other takes than
# 01_01 and 05_02; it gives no ratio for its run; 13_29 is its long sequence (Section 4.1);
# its "walk-jump-walk" (1199 frames) is not among ours, 01_07 (walk, climb, jump down, walk)
# is the nearest in kind.
PAPER = {
    "02_01": ("walk", 343, 16, 4.6),
    "09_01": ("run", None, None, None),
    "01_01": ("jump", 439, 24, 5.5),
    "05_02": ("dance", 1033, 37, 3.5),
    "13_29": ("long (13-29)", 4592, 188, 4.1),
    "01_07": ("walk-jump-walk", 1199, 50, 4.17),
}
SEED_SPREAD_MAX_FRAMES = 1500


def main(argv: list[str]) -> int:
    data = Path(argv[1]) if len(argv) > 1 else DATA
    paths = sorted((data / "cmu").glob("*.bvh"))
    if not paths:
        print(f"no CMU clips in {data / 'cmu'}", file=sys.stderr)
        return 1
    print("# Characteristic-curve defaults vs the paper's Table 1")
    print(
        f"# kinds={','.join(curves.DEFAULT_KINDS)} smoothing={curves.DEFAULT_SMOOTHING} s "
        f"min_gap={curves.DEFAULT_MIN_GAP} s; random_state=0, t-SNE n_jobs={TSNE_DEFAULTS['n_jobs']}, "
        f"max_iter={TSNE_DEFAULTS['max_iter']}"
    )
    print(
        f"# python {platform.python_version()}, numpy {np.__version__}, scikit-learn {sklearn.__version__}, "
        f"openTSNE {openTSNE.__version__}; seconds are wall time on a shared 2-core machine"
    )
    print()
    header = (
        f"{'clip':<6} {'category':<15} {'embedding':<9} {'frames':>6} {'keys':>5} {'ratio%':>6} "
        f"{'seconds':>7}  {'paper frames':>12} {'keys':>5} {'ratio%':>6}  {'t-SNE seeds 0-2 ratio%':<22}"
    )
    print(header)
    print("-" * len(header))
    ratios: dict[str, list[float]] = {m: [] for m in EMBEDDINGS}
    for path in paths:
        clip = features.make_clip(io.read(path))
        X = clip.feature_matrix("channels")
        category, p_frames, p_keys, p_ratio = PAPER.get(path.stem, ("?", None, None, None))
        for method in EMBEDDINGS:
            start = time.perf_counter()
            Y = embed(X, method, random_state=0)
            keys = curves.select_from_embedding(Y, fps=clip.fps)
            seconds = time.perf_counter() - start
            ratio = 100.0 * keys.size / clip.n_frames
            ratios[method].append(ratio)
            spread = ""
            if method == "tsne" and clip.n_frames <= SEED_SPREAD_MAX_FRAMES:
                seeds = [ratio] + [
                    100.0
                    * curves.select_from_embedding(embed(X, "tsne", random_state=s), fps=clip.fps).size
                    / clip.n_frames
                    for s in (1, 2)
                ]
                spread = " ".join(f"{r:.1f}" for r in seeds)
            paper = f"{p_frames:>12} {p_keys:>5} {p_ratio:>6.2f}" if p_frames else f"{'-':>12} {'-':>5} {'-':>6}"
            print(
                f"{path.stem:<6} {category:<15} {method:<9} {clip.n_frames:>6} {keys.size:>5} {ratio:>6.2f} "
                f"{seconds:>7.1f}  {paper}  {spread}",
                flush=True,
            )
    print()
    for method, values in ratios.items():
        print(
            f"# {method}: ratio % over clips min {min(values):.2f}, median {np.median(values):.2f}, "
            f"max {max(values):.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
