"""The first release's outputs, pinned: every golden command gives the same keys and errors.

The records in ``tests/data/golden/`` were made by ``tools/golden.py`` with the code before the
redesign (commit 2bc79c9). Each is run again here through the CLI; every value of the old
output must be in the new one, equal (floats to 1e-9 relative, as the arithmetic may be
reordered); the new output may add fields. Run times are left out on both sides.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from keyposes.cli import main

REPO = Path(__file__).resolve().parents[2]
GOLDEN = sorted((REPO / "tests" / "data" / "golden").glob("*.json"))
VOLATILE = frozenset({"seconds", "embedding_seconds"})
# Deliberate changes of form, not of keys or errors: the batch summary's "settings" block is
# now the one Settings record (Settings.to_dict() plus the reading options) in place of the
# flat mapping batch used to pop apart.
# The batch summary streams (issue 13): it no longer holds every clip's row ("clips"); the rows
# are in summary.csv and records.jsonl, and "worst_clips" holds the worst 20, worst first.
# The t-SNE thread count's default became automatic (None: every core from 2,000 frames; issue
# 12): the keys and errors are unchanged (the embedding does not depend on it), only the
# recorded setting is.
# Joint positions are now computed in blocks (issue 13) and differ from the first release's by
# at most 8.5e-14 cm; t-SNE on the positions features amplifies that into another embedding
# (one key of 23 moves by 2 frames on 09_01), so that one result is no longer pinned. Every
# other method on the same features is.
# The Euler filter (issue 9) puts the ASF/AMC pair's root rotations on the equivalent triple
# nearest the previous frame (the AMC root flips through gimbal there): the channel-space keys
# (greedy, optimal, curves on PCA of the channels) and every channel error change on that pair,
# while the uniform keys and every position error stay pinned.
_PAIR_CHANNELS = frozenset(
    f"/clips[0]/results/{m}/{k}"
    for m in ("greedy", "optimal", "curves:pca", "uniform")
    for k in (
        "keys",
        "mae",
        "rmse",
        "max_abs",
        "max_abs_frame",
        "max_abs_channel",
        "mae_raw",
        "position_mean_cm",
        "position_p99_cm",
        "position_max_cm",
        "position_max_frame",
        "position_max_joint",
    )
    if m != "uniform" or k in ("mae", "rmse", "max_abs", "max_abs_frame", "max_abs_channel", "mae_raw")
)
CHANGED = {
    "batch_sample_uniform": frozenset({"/settings", "/clips"}),
    "compare_pair_rate": _PAIR_CHANNELS,
    "extract_pair_optimal": frozenset({"/keys", "/errors"}),
    # a cm budget with --method optimal is now the exact position-space optimum (issue 9):
    # 67 keys within 3 cm on this walk where the first release's bisection kept 114
    "compare_bandai_budget": frozenset({"/clips[0]/results/optimal"}),
    "extract_sample_curves_tsne": frozenset({"/params/embedding/n_jobs"}),
    "compare_cmu_09_01_positions": frozenset({"/clips[0]/results/curves:tsne"}),
}


def _contains(new, old, where="", skip=frozenset()) -> list[str]:
    """Where ``new`` differs from ``old`` (ignoring what ``new`` adds and the paths in ``skip``)."""
    if where in skip:
        return []
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return [f"{where}: {type(new).__name__} instead of an object"]
        out = []
        for k, v in old.items():
            if k in VOLATILE:
                continue
            if k not in new:
                if f"{where}/{k}" not in skip:
                    out.append(f"{where}/{k}: missing")
            else:
                out.extend(_contains(new[k], v, f"{where}/{k}", skip))
        return out
    if isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            return [f"{where}: {new!r} != {old!r}"]
        pairs = enumerate(zip(new, old, strict=True))
        return [d for i, (n, o) in pairs for d in _contains(n, o, f"{where}[{i}]", skip)]
    if isinstance(old, float) and isinstance(new, (int, float)) and not isinstance(new, bool):
        return [] if math.isclose(new, old, rel_tol=1e-9, abs_tol=1e-12) else [f"{where}: {new!r} != {old!r}"]
    return [] if new == old and type(new) is type(old) else [f"{where}: {new!r} != {old!r}"]


@pytest.mark.slow
@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_golden_output(path, monkeypatch, capsys, tmp_path, request):
    golden = json.loads(path.read_text())
    args = golden["args"]
    if any(a.startswith("../shared/data") for a in args):
        request.getfixturevalue("shared_data")  # skips where ../shared/data is absent
    monkeypatch.chdir(REPO)
    argv = [a.replace("{out}", str(tmp_path / "out")) for a in args]
    if args[0] != "info":
        argv.append("--quiet")
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0
    diffs = _contains(json.loads(out), golden["output"], skip=CHANGED.get(path.stem, frozenset()))
    assert not diffs, "\n".join(diffs[:20])


def test_the_comparison_sees_differences():
    old = {"keys": [1, 5, 9], "errors": {"mae": 0.5, "joint": "Hips"}, "seconds": 3.0}
    assert _contains({"keys": [1, 5, 9], "errors": {"mae": 0.5, "joint": "Hips"}, "extra": 1}, old) == []
    assert _contains({"keys": [1, 6, 9], "errors": {"mae": 0.5, "joint": "Hips"}}, old) == ["/keys[1]: 6 != 5"]
    assert _contains({"keys": [1, 5, 9], "errors": {"mae": 0.5000001, "joint": "Hips"}}, old)
    assert _contains({"keys": [1, 5, 9], "errors": {"joint": "Hips"}}, old) == ["/errors/mae: missing"]
    assert _contains({"keys": [1, 5, 9], "errors": {"mae": 0.5, "joint": "Spine"}}, old)
