"""Regenerate the golden CLI records in ``tests/data/golden/`` (the redesign's safety net).

Each case is one ``keyposes ... --json`` command; its JSON output (run times left out) is
stored beside the command that made it, and ``tests/golden/test_golden.py`` runs the command again
and checks that every key, count and error is the same. Paths are relative to the checkout,
so the records hold the same ``source`` on every machine; cases reading ``../shared/data``
are skipped here and in the test where it is absent.

Run from anywhere::

    PYTHONPATH=src python tools/golden.py            # every case
    PYTHONPATH=src python tools/golden.py info_pair  # the cases named
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "tests" / "data" / "golden"
SAMPLE = "src/keyposes/data/02_01_walk.bvh"
DATA = "../shared/data"

# name -> CLI arguments (``{out}`` is a fresh temporary folder)
CASES: dict[str, list[str]] = {
    "info_sample": ["info", SAMPLE, "--json"],
    "extract_sample_curves_tsne": ["extract", SAMPLE, "--json"],
    "extract_sample_uniform_keys": ["extract", SAMPLE, "--method", "uniform", "--keys", "20", "--json"],
    "extract_sample_greedy_rate": ["extract", SAMPLE, "--method", "greedy", "--rate", "0.05", "--json"],
    "extract_sample_optimal_keys": ["extract", SAMPLE, "--method", "optimal", "--keys", "20", "--json"],
    "extract_sample_optimal_exact_budget": [
        "extract",
        SAMPLE,
        "--method",
        "optimal",
        "--max-error",
        "5",
        "--error-measure",
        "max_abs",
        "--json",
    ],
    "extract_sample_curves_pca_budget": [
        "extract",
        SAMPLE,
        "--method",
        "curves",
        "--embedding",
        "pca",
        "--max-error",
        "4",
        "--json",
    ],
    "extract_sample_curves_isomap_kinds": [
        "extract",
        SAMPLE,
        "--embedding",
        "isomap",
        "--kinds",
        "extrema,inflections",
        "--min-gap",
        "0.1",
        "--keep-reference-frame",
        "--json",
    ],
    "compare_sample_default": ["compare", SAMPLE, "--json"],
    "compare_sample_pca_isomap_keys": [
        "compare",
        SAMPLE,
        "--embeddings",
        "pca,isomap",
        "--keys",
        "15",
        "--rebuild",
        "linear",
        "--json",
    ],
    "batch_sample_uniform": ["batch", SAMPLE, "--method", "uniform", "--keys", "10", "--out", "{out}", "--json"],
    "info_pair": ["info", f"{DATA}/asfamc/01.asf", f"{DATA}/asfamc/01_01.amc", "--json"],
    "compare_cmu_09_01_positions": [
        "compare",
        f"{DATA}/cmu/09_01.bvh",
        "--methods",
        "curves,greedy,optimal",
        "--embeddings",
        "pca,isomap,tsne",
        "--rate",
        "0.05",
        "--features",
        "positions",
        "--json",
    ],
    "compare_bandai_budget": [
        "compare",
        f"{DATA}/other/bandai_namco/dataset-1_walk_normal_001.bvh",
        "--methods",
        "curves,uniform,greedy,optimal",
        "--embeddings",
        "pca,isomap",
        "--max-error",
        "3",
        "--json",
    ],
    "extract_pair_optimal": [
        "extract",
        f"{DATA}/asfamc/01_01.amc",
        "--asf",
        f"{DATA}/asfamc/01.asf",
        "--method",
        "optimal",
        "--keys",
        "60",
        "--json",
    ],
    "compare_pair_rate": [
        "compare",
        f"{DATA}/asfamc/01_01.amc",
        "--asf",
        f"{DATA}/asfamc/01.asf",
        "--methods",
        "uniform,greedy,optimal,curves",
        "--embeddings",
        "pca",
        "--rate",
        "0.02",
        "--json",
    ],
}

# run times differ from run to run; everything else must not
VOLATILE = frozenset({"seconds", "embedding_seconds"})


def strip(obj):
    """``obj`` without its run times (recursively)."""
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def needs_data(args: list[str]) -> bool:
    return any(a.startswith(DATA) for a in args)


def run(args: list[str]):
    """The stripped JSON output of ``keyposes ARGS --quiet`` run in the checkout."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [a.replace("{out}", tmp) for a in args] + ["--quiet"] * (args[0] not in ("info",))
        proc = subprocess.run(
            [sys.executable, "-m", "keyposes", *argv],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=False,
        )
    if proc.returncode not in (0,):
        raise SystemExit(f"keyposes {' '.join(argv)}: exit {proc.returncode}\n{proc.stderr}")
    return strip(json.loads(proc.stdout))


def main(names: list[str]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name in names or list(CASES):
        args = CASES[name]
        if needs_data(args) and not (REPO / DATA).is_dir():
            print(f"skip {name}: {DATA} is absent", file=sys.stderr)
            continue
        record = {"args": args, "output": run(args)}
        (OUT / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")
        print(f"wrote {name}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
