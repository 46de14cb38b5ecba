"""Keys needed for a cm budget, and joint errors at a fixed rate, for every method on every clip.

    PYTHONPATH=src python benchmarks/position_results.py [--data ../shared/data] [--no-curves]

Writes ``benchmarks/results/position_results.json`` and the section between the markers
``<!-- position-results:begin -->`` and ``<!-- position-results:end -->`` of ``docs/results.md``
(appended when absent). Errors are joint positions in cm on the clip rebuilt as it is played
(slerp of joint rotations, linear translations: ``rebuilt_positions(clip, keys, mode="slerp")``).

1. Keys needed at 1, 2 and 5 cm (every joint, every frame): for uniform, greedy and the
   channel-space optimum (``optimal``, "sse" on the Euler-filtered channels) the smallest count
   whose keys meet the budget, found by scanning counts upward (the error is not monotone in the
   count); for the position optimum ``optimal.positions.fewest_keys`` (exact).
2. Joint p99 and max at 5 % keys. The position optimum there is the minimax optimum over key
   sets of *at most* that many keys (bisection on the budget of ``fewest_keys``, to 0.5 %),
   topped up to the count by splitting at the worst joint error.
3. At 4 % keys (the paper's rate), the joint p99 of every method divided by uniform's, with the
   Euler filter (now the default of ``make_clip``) and, for the channel-space methods, without.
"""

from __future__ import annotations

import argparse
import dataclasses
import heapq
import json
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BUDGETS = (1.0, 2.0, 5.0)
BEGIN, END = "<!-- position-results:begin -->", "<!-- position-results:end -->"
CATEGORY = {
    "01_01.bvh": "jump",
    "01_07.bvh": "mixed",
    "02_01.bvh": "walk",
    "05_02.bvh": "dance",
    "09_01.bvh": "run",
    "13_29.bvh": "mixed (long)",
    "10_01.bvh": "kick",
    "131_01.bvh": "walk",
    "dataset-1_walk_normal_001.bvh": "walk",
    "dataset-1_kick_normal_001.bvh": "kick",
    "Brekel_03_11_2016_15_47_42_body1.bvh": "other",
    "AV_8Walk_Meredith_HVHA_Rep1.bvh": "walk",
}


def say(*a):
    print(*a, file=sys.stderr, flush=True)


def greedy_order(X, n_max):
    """The frames greedy adds, in order (its keys for K are the first K): greedy.greedy_keys' heap."""
    from keyposes.selection.greedy import _worst

    n = X.shape[0]
    order = [0, n - 1]
    heap = []

    def push(i, j):
        if j - i >= 2:
            e, t = _worst(X, i, j)
            heapq.heappush(heap, (-e, i, j, t))

    push(0, n - 1)
    while len(order) < n_max and heap:
        _, i, j, t = heapq.heappop(heap)
        order.append(t)
        push(i, t)
        push(t, j)
    return order


def first_within(model, keys_for, E, n_max):
    from keyposes.selection.optimal.position_cost import keys_cost

    for k in range(2, n_max + 1):
        if keys_cost(model, keys_for(k), stop=E) <= E:
            return k
    return None


def minimax_at_most(model, n_keys, rel_tol=0.005):
    """Smallest budget (to rel_tol) whose fewest keys are at most n_keys, and those keys."""
    from keyposes.selection import uniform
    from keyposes.selection.optimal import positions as position_optimal
    from keyposes.selection.optimal.position_cost import keys_cost

    hi = keys_cost(model, uniform.uniform_keys(model.n_frames, n_keys))
    best = uniform.uniform_keys(model.n_frames, n_keys)
    lo = 0.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi) if lo > 0 else hi / 4
        r = position_optimal.fewest_keys(model, mid)
        if r.n_keys <= n_keys:
            hi, best = r.error, r.keys
        else:
            lo = mid
    return best


def top_up(clip, keys, n_keys):
    """Split at the frame of the worst joint error until there are n_keys keys."""
    from keyposes.reconstruction import rebuilt_positions

    keys = sorted(int(k) for k in keys)
    while len(keys) < n_keys:
        err = np.linalg.norm(rebuilt_positions(clip, keys) - clip.positions, axis=-1).max(axis=1)
        err[keys] = -1
        keys = sorted(keys + [int(np.argmax(err))])
    return np.array(keys, dtype=np.int64)


def errors_of(clip, keys):
    from keyposes.metrics import channel_errors, position_errors
    from keyposes.reconstruction import interpolate, rebuilt_positions

    e = position_errors(clip.positions, rebuilt_positions(clip, keys))
    ch = channel_errors(clip.channels, interpolate(clip.channels, keys), clip.rotation_columns)
    return {
        "p99": e["position_p99_cm"],
        "max": e["position_max_cm"],
        "mean": e["position_mean_cm"],
        "channel_max_abs": ch["max_abs"],
    }


def run_clip(path, root, use_curves):
    import keyposes as kp
    from keyposes.features import make_clip, unwrapped_channels
    from keyposes.io import read
    from keyposes.selection import uniform
    from keyposes.selection.optimal import channels as optimal
    from keyposes.selection.optimal import position_cost
    from keyposes.selection.optimal import positions as position_optimal

    def keys(name, c, n_keys):
        emb = kp.embed(c.channels) if name == "curves" else None
        return kp.select(kp.inputs_for(c, name, embedding=emb), name, kp.Budget(n_keys=n_keys))

    motion = read(path)
    clip = make_clip(motion)
    n = clip.n_frames
    model = position_cost.position_model(clip)
    rec = {
        "clip": path.relative_to(root).as_posix(),
        "category": CATEGORY.get(path.name, ""),
        "frames": n,
        "budgets": {},
        "at_5pct": {},
        "at_4pct": {},
    }
    t0 = time.perf_counter()
    n_max = n
    order = greedy_order(clip.channels, n_max)
    path_opt = None
    for E in BUDGETS:
        u = first_within(model, lambda k: uniform.uniform_keys(n, k), E, n)
        g = first_within(model, lambda k: np.sort(np.array(order[:k], dtype=np.int64)), E, len(order))
        cap = min(n, max(50, 2 * u + 10))
        if path_opt is None or path_opt.max_keys < cap:
            path_opt = optimal.optimal_path(clip.channels, max_keys=cap)
        c = first_within(model, path_opt.keys, E, cap)
        t = time.perf_counter()
        p = position_optimal.fewest_keys(model, E)
        rec["budgets"][f"{E:g}"] = {
            "uniform": u,
            "greedy": g,
            "channel_optimal": c,
            "channel_optimal_cap": cap,
            "position_optimal": p.n_keys,
            "position_seconds": time.perf_counter() - t,
        }
        say(f"  {E:g} cm: uniform {u}, greedy {g}, channel-optimal {c}, position-optimal {p.n_keys}")
    k5 = max(2, int(round(0.05 * n)))
    keys5 = {
        "uniform": keys("uniform", clip, k5),
        "greedy": keys("greedy", clip, k5),
        "channel_optimal": keys("optimal", clip, k5),
        "position_optimal": top_up(clip, minimax_at_most(model, k5), k5),
    }
    rec["n_keys_5pct"] = k5
    rec["at_5pct"] = {m: errors_of(clip, k) for m, k in keys5.items()}
    k4 = max(2, int(round(0.04 * n)))
    raw = dataclasses.replace(
        clip, channels=unwrapped_channels(motion.frames(clip.start, clip.start + n), euler_filter_angles=False)
    )
    sel = {
        "uniform": lambda c: keys("uniform", c, k4),
        "greedy": lambda c: keys("greedy", c, k4),
        "channel_optimal": lambda c: keys("optimal", c, k4),
        "quaternion": lambda c: keys("quaternion", c, k4),
        "saliency": lambda c: keys("saliency", c, k4),
    }
    if use_curves:
        sel["curves"] = lambda c: keys("curves", c, k4)
    rec["n_keys_4pct"] = k4
    for m, f in sel.items():
        e = errors_of(clip, f(clip))
        entry = {"filtered": e}
        if m in ("greedy", "channel_optimal", "curves"):  # the methods that read the channels
            entry["unfiltered"] = errors_of(raw, f(raw))
        rec["at_4pct"][m] = entry
    k = keys("uniform", clip, k4)
    rec["uniform_unfiltered_max_abs"] = errors_of(raw, k)["channel_max_abs"]
    rec["seconds"] = time.perf_counter() - t0
    return rec


def ratio(a, b):
    return "" if a is None or b is None else f"{a / b:.2f}"


def render(records, seconds, use_curves):
    from keyposes.versions import versions

    v = versions()
    L = [BEGIN, "", "## Where a viewer sees it: keys for a cm budget (position-space optimum)", ""]
    L.append(
        f"Generated by `python benchmarks/position_results.py` on {date.today().isoformat()} in {seconds:.0f} s "
        f"(keyposes {v['keyposes']}, numpy {v['numpy']}, numba {v['numba']}; 2 shared cores). Raw numbers: "
        "`benchmarks/results/position_results.json`. Every clip of the developer set (BVH); errors are joint "
        "positions in cm on the clip as an engine plays it (slerp of joint rotations, linear translations), "
        "every joint counted. Channel-space methods read the Euler-filtered channels (the default now).\n"
    )
    L.append("### Keys needed for a worst-joint budget\n")
    L.append(
        "Smallest count whose keys keep every joint on every frame within the budget. uniform, greedy and "
        "channel-optimal: found by scanning counts upward from 2 (their error is not monotone in the count); "
        "position-optimal: `position_optimal.fewest_keys`, the exact fewest (no smaller key set meets the "
        "budget). In brackets: the ratio to uniform.\n"
    )
    head = "| clip | category | frames |" + "".join(
        f" {m} {E:g} cm |" for E in BUDGETS for m in ("uniform", "greedy", "ch-opt", "pos-opt")
    )
    L.append(head)
    L.append("|---" * (3 + 4 * len(BUDGETS)) + "|")
    for r in records:
        cells = []
        for E in BUDGETS:
            b = r["budgets"][f"{E:g}"]
            u = b["uniform"]
            cells.append(str(u))
            for m in ("greedy", "channel_optimal", "position_optimal"):
                val = b[m]
                cells.append(f">{b['channel_optimal_cap']}" if val is None else f"{val} ({ratio(val, u)})")
        L.append(f"| `{r['clip']}` | {r['category']} | {r['frames']} | " + " | ".join(cells) + " |")
    L.append("")
    L.append(
        "Where uniform needs nearly every frame, frames deviate from the midpoint of their neighbours by more "
        "than the budget (421 frames by more than 1 cm on `01_07`, 158 on `05_02`, with a one-frame 33 cm spike "
        "of `01_07`'s LeftToeBase; measured with `positions[t] - (positions[t-1] + positions[t+1]) / 2`): such "
        "a frame must be a key or next to one, and evenly spaced keys only land there when nearly every frame "
        "is a key. The other methods place keys there.\n"
    )
    pos2 = [(r, r["budgets"]["2"]["position_optimal"] / r["budgets"]["2"]["uniform"]) for r in records]
    L.append(
        "At 2 cm the position optimum needs "
        + ", ".join(
            f"{100 * (1 - x):.0f} % fewer keys than uniform on `{Path(r['clip']).name}` ({r['category']})"
            for r, x in pos2
        )
        + ".\n"
    )
    by_name = {Path(r["clip"]).name: r for r in records}
    sal = [
        ("walk", "02_01.bvh", 415, {10: 18, 5: 26}),
        ("jump", "01_01.bvh", 483, {5: 28}),
        ("dance", "05_02.bvh", 1829, {10: 132, 5: 132}),
    ]
    parts = []
    for cat, name, frames, figs in sal:
        r = by_name.get(name)
        if r is None or "5" not in r["budgets"]:
            continue
        ours = 100 * r["budgets"]["5"]["position_optimal"] / r["frames"]
        parts.append(
            f"{cat}: Salient Poses kept {100 * figs[5] / frames:.1f} % of the frames of its "
            f"{frames}-frame clip at 5 cm; the position optimum keeps {ours:.1f} % of `{name}` "
            f"({r['frames']} frames)"
        )
    L.append(
        "**Against Salient Poses** (`../shared/ANCHORS.md`): its figures are on *other* takes (CMU clips "
        "outside the developer set), so only the share of frames kept compares, and only loosely: "
        + "; ".join(parts)
        + ". By construction the position optimum needs no more keys than any other "
        "key set on the same clip (Salient's and uniform's included); the table above checks that against "
        "uniform on every clip.\n"
    )
    L.append("### Joint error at 5 % keys\n")
    L.append(
        "p99 / max over every frame and joint, cm. position-optimal: the minimax optimum over key sets of at "
        "most that many keys (bisection on the budget of `fewest_keys`, to 0.5 %), topped up to the count by "
        "splitting at the worst joint error.\n"
    )
    ms = ("uniform", "greedy", "channel_optimal", "position_optimal")
    L.append("| clip | keys | " + " | ".join(ms) + " |")
    L.append("|---" * (2 + len(ms)) + "|")
    for r in records:
        L.append(
            f"| `{r['clip']}` | {r['n_keys_5pct']} | "
            + " | ".join(f"{r['at_5pct'][m]['p99']:.2f} / {r['at_5pct'][m]['max']:.2f}" for m in ms)
            + " |"
        )
    L.append("")
    L.append("### The Euler filter: joint p99 at 4 % keys, divided by uniform's\n")
    L.append(
        "Every method at 4 % of the frames (the paper's rate); the joint p99 divided by uniform's at the same "
        "count. Channel-space methods (greedy, channel-optimal"
        + (", curves" if use_curves else "")
        + ") are shown with the Euler filter (as `make_clip` now does) and, after the slash, on the channels "
        "only unwrapped (as before). quaternion and saliency do not read the channels.\n"
    )
    meths = ["greedy", "channel_optimal", "quaternion", "saliency"] + (["curves"] if use_curves else [])
    L.append("| clip | keys | uniform p99 cm | " + " | ".join(meths) + " | uniform channel max_abs (filtered / not) |")
    L.append("|---" * (4 + len(meths)) + "|")
    for r in records:
        a = r["at_4pct"]
        up = a["uniform"]["filtered"]["p99"]
        cells = []
        for m in meths:
            s = f"{a[m]['filtered']['p99'] / up:.2f}"
            if "unfiltered" in a[m]:
                s += f" / {a[m]['unfiltered']['p99'] / up:.2f}"
            cells.append(s)
        # uniform's keys do not depend on the channels; its channel error does
        raw_ch = r.get("uniform_unfiltered_max_abs")
        L.append(
            f"| `{r['clip']}` | {r['n_keys_4pct']} | {up:.2f} | "
            + " | ".join(cells)
            + f" | {a['uniform']['filtered']['channel_max_abs']:.1f}"
            + (f" / {raw_ch:.1f}" if raw_ch is not None else "")
            + " |"
        )
    worst = max(r["at_4pct"]["greedy"]["filtered"]["p99"] / r["at_4pct"]["uniform"]["filtered"]["p99"] for r in records)
    L.append("")
    L.append(f"Largest greedy / uniform p99 ratio with the filter: {worst:.2f}.\n")
    L.append(END)
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results.md")
    ap.add_argument("--no-curves", action="store_true", help="leave out the paper's method (t-SNE, the slow one)")
    ap.add_argument("--render-only", action="store_true", help="rewrite the docs section from the JSON of a run")
    args = ap.parse_args(argv)
    out_json = REPO / "benchmarks" / "results" / "position_results.json"
    if args.render_only:
        saved = json.loads(out_json.read_text())
        write_section(args.out, render(saved["clips"], saved["seconds"], saved["curves"]))
        return 0
    t = time.perf_counter()
    records = []
    for path in sorted(args.data.rglob("*.bvh")):
        say(path.name)
        rec = run_clip(path, args.data, not args.no_curves)
        records.append(rec)
    seconds = time.perf_counter() - t
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(
        json.dumps({"seconds": seconds, "curves": not args.no_curves, "clips": records}, indent=1) + "\n"
    )
    section = render(records, seconds, not args.no_curves)
    write_section(args.out, section)
    print(section)
    return 0


def write_section(out: Path, section: str) -> None:
    """Replace the marked section of ``out`` (append it when absent), through the atomic writer."""
    from keyposes.io._atomic import atomic_write_text

    text = out.read_text() if out.exists() else ""
    if BEGIN in text and END in text:
        text = text[: text.index(BEGIN)] + section + text[text.index(END) + len(END) + 1 :]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    atomic_write_text(out, text)


if __name__ == "__main__":
    sys.exit(main())
