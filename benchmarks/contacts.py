"""Feet on every developer clip at a 2 cm budget: keys, worst joint error and foot skate for
uniform, the position optimum, the optimum with contact keys, and the optimum with a 0.5 cm
foot drift; and the same two optima with cubic keys (``--interpolation cubic``).

    PYTHONPATH=src python benchmarks/contacts.py [--data ../shared/data] [--budget 2] [--drift 0.5]

Writes ``benchmarks/results/contacts.txt`` and ``benchmarks/results/contacts.json``, and the
table between ``<!-- contacts:begin -->`` and ``<!-- contacts:end -->`` of ``docs/results.md``
(appended when absent). Every row is ``keyposes.extract`` with a cm budget on the worst joint
(``--max-error 2``; uniform's count found by bisection, as ``keyposes extract --method uniform
--max-error 2`` does); the skate measures are the fields of ``Errors`` (docs/contacts.md).
CPU seconds per run are printed for information only (the machine was shared).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- contacts:begin -->", "<!-- contacts:end -->"


def say(*a):
    print(*a, file=sys.stderr, flush=True)


def clips(data: Path) -> list[Path]:
    files = sorted(data.glob("cmu/*.bvh")) + sorted(data.glob("other/*/*.bvh"))
    amc = data / "asfamc" / "01_01.amc"
    return files + ([amc] if amc.exists() else [])


def variants(budget: float, drift: float):
    import keyposes as kp
    from keyposes.key_constraints import KeyConstraints

    b = kp.Budget(max_error=budget)
    return [
        ("uniform", kp.Settings(method="uniform", budget=b)),
        ("optimum", kp.Settings(method="optimal", budget=b)),
        ("+ contact keys", kp.Settings(method="optimal", budget=b, constraints=KeyConstraints(contact_keys=True))),
        (
            f"+ foot drift {drift:g}",
            kp.Settings(method="optimal", budget=b, constraints=KeyConstraints(foot_drift=drift)),
        ),
        ("cubic optimum", kp.Settings(method="optimal", budget=b, interpolation="cubic")),
        (
            f"cubic + foot drift {drift:g}",
            kp.Settings(
                method="optimal", budget=b, interpolation="cubic", constraints=KeyConstraints(foot_drift=drift)
            ),
        ),
    ]


def run(data: Path, budget: float, drift: float) -> list[dict]:
    import keyposes as kp
    from keyposes.contacts import clip_contacts
    from keyposes.foot_skate import skating_pairs

    rows = []
    for path in clips(data):
        motion = kp.read(path)
        for name, settings in variants(budget, drift):
            t0 = time.process_time()
            ex = kp.extract(motion, settings)
            r = ex.result
            cpu = time.process_time() - t0
            e = r.errors
            # where the rebuild's extra skating pairs are: on frames the original has planted, or
            # in the swing (a fast toe that dips under GMD's 5 cm in the rebuild)
            c = clip_contacts(ex.clip)
            added_in = added_out = None
            if c.has_feet:
                was = skating_pairs(c, ex.clip.positions, ex.clip.fps)
                now = skating_pairs(c, ex.rebuilt_positions, ex.clip.fps)
                toes = [leg[-1] for leg in c.legs]
                planted = c.in_contact[:-1, toes] & c.in_contact[1:, toes]
                added = now & ~was
                added_in, added_out = int((added & planted).sum()), int((added & ~planted).sum())
            row = {
                "clip": path.name,
                "frames": r.n_frames_used,
                "variant": name,
                "keys": r.n_keys,
                "stored_floats": r.stored_floats,
                "max_cm": e.position_max_cm,
                "skate_cm": e.skate_cm,
                "stance_drift_max_cm": e.stance_drift_max_cm,
                "skating_ratio_original": e.skating_ratio_original,
                "skating_ratio": e.skating_ratio,
                "added_pairs_planted": added_in,
                "added_pairs_swing": added_out,
                "cpu_s": round(cpu, 3),
            }
            rows.append(row)
            say(f"{path.name:40s} {name:18s} {r.n_keys:5d} keys  max {e.position_max_cm:.3f} cm  {cpu:.1f} s")
    return rows


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


def table(rows: list[dict], budget: float, drift: float) -> str:
    lines = [
        "| clip | frames | variant | keys | floats | max cm | skate_cm | stance_drift_max_cm | "
        "skating ratio, original | skating ratio, rebuild | skating pairs added: planted / swing |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['clip']} | {r['frames']} | {r['variant']} | {r['keys']} | {r['stored_floats']} | "
            f"{r['max_cm']:.3f} | "
            f"{_f(r['skate_cm'], '.3f')} | {_f(r['stance_drift_max_cm'], '.3f')} | "
            f"{_f(r['skating_ratio_original'], '.3f')} | {_f(r['skating_ratio'], '.3f')} | "
            f"{_f(r['added_pairs_planted'], 'd')} / {_f(r['added_pairs_swing'], 'd')} |"
        )
    return "\n".join(lines)


def targets(rows: list[dict], drift: float) -> list[str]:
    """The issue's targets, clip by clip: where they are met and where not."""
    out = []
    by = {}
    for r in rows:
        by.setdefault(r["clip"], {})[r["variant"]] = r
    name = f"+ foot drift {drift:g}"
    for clip, v in by.items():
        base, fd, cfd = v["optimum"], v[name], v[f"cubic + foot drift {drift:g}"]
        more = fd["keys"] / base["keys"] - 1.0
        drift_ok = fd["stance_drift_max_cm"] is None or fd["stance_drift_max_cm"] <= drift + 1e-9
        out.append(
            f"{clip}: foot drift {_f(fd['stance_drift_max_cm'], '.3f')} cm "
            f"({'<=' if drift_ok else '>'} {drift:g}), {100 * more:+.1f} % keys over the plain optimum "
            f"({'within' if more <= 0.25 + 1e-12 else 'OVER'} 25 %); cubic keys with the foot drift: "
            f"{cfd['keys']} keys ({100 * (cfd['keys'] / base['keys'] - 1.0):+.1f} %), "
            f"{100 * (cfd['stored_floats'] / base['stored_floats'] - 1.0):+.1f} % floats over the plain linear optimum"
        )
        for label, r in v.items():
            if r["skating_ratio"] is None:
                continue
            rise = r["skating_ratio"] - r["skating_ratio_original"]
            if rise > 0.01:
                out.append(
                    f"  {label}: skating ratio {r['skating_ratio']:.3f}, original "
                    f"{r['skating_ratio_original']:.3f} (+{rise:.3f}: OVER the 0.01 target)"
                )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--budget", type=float, default=2.0)
    ap.add_argument("--drift", type=float, default=0.5)
    ap.add_argument("--no-docs", action="store_true", help="do not rewrite docs/results.md")
    args = ap.parse_args(argv)
    import numba
    import numpy

    rows = run(args.data, args.budget, args.drift)
    head = (
        f"Feet at a {args.budget:g} cm budget (worst joint, every frame), foot drift {args.drift:g} cm; "
        f"{platform.machine()}, 2 cores (shared by several jobs), numpy {numpy.__version__}, "
        f"numba {numba.__version__}; CPU seconds per run in contacts.json, for information only. "
        "Skating pairs added: frame pairs GMD counts as skating in the rebuild and not in the original, "
        "on frames the original has that toe planted / in its swing."
    )
    text = "\n".join(
        [
            head,
            "",
            table(rows, args.budget, args.drift),
            "",
            "Targets, clip by clip:",
            "",
            "```",
            *targets(rows, args.drift),
            "```",
            "",
        ]
    )
    out = REPO / "benchmarks" / "results"
    (out / "contacts.txt").write_text(text)
    (out / "contacts.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(text)
    if not args.no_docs:
        doc = REPO / "docs" / "results.md"
        body = doc.read_text()
        block = f"{BEGIN}\n{text}\n{END}"
        if BEGIN in body and END in body:
            body = body[: body.index(BEGIN)] + block + body[body.index(END) + len(END) :]
        else:
            body = body.rstrip("\n") + "\n\n## Feet at 2 cm: contact keys and foot drift\n\n" + block + "\n"
        doc.write_text(body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
