"""``keyposes extract`` (one clip) and ``keyposes demo`` (the bundled sample)."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from keyposes.cli import _options as o
from keyposes.cli import export as export_command
from keyposes.clip import NO_POSITIONS
from keyposes.errors import CapNotCertifiedWarning, SettingsError
from keyposes.motion import Motion
from keyposes.outputs import dumps, extraction_outputs, keys_line, summary_line, write_extraction
from keyposes.pipeline import HINT_METHODS, extract, keys_by_other_methods
from keyposes.result import Extraction
from keyposes.sample import sample_path


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("extract", help="key frames of one clip, with the rebuilt clip's errors")
    p.add_argument("file", metavar="FILE", help=o.FILE_HELP)
    o.add_extract_options(p)
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write DIR/<stem>.keys.json (and .rebuilt.bvh with --bvh); an existing record of another "
        "clip of the same name is never overwritten (the command stops and says so)",
    )
    p.add_argument(
        "--bvh",
        action="store_true",
        help="also write the clip rebuilt from its keys (needs --out), frame for frame as long as the "
        "original: frame k of one is frame k of the other, frames not used copied as they were",
    )
    p.add_argument("--json", action="store_true", help="print the keys record as JSON on stdout")
    export_command.add_export_options(p, required=False)
    p.set_defaults(func=run)

    p = sub.add_parser("demo", help="run the paper's method on the bundled sample walk and write its outputs")
    p.add_argument("--out", default="keyposes-out", metavar="DIR", help="where the outputs go (default: %(default)s)")
    o.add_extract_options(p)
    p.set_defaults(func=demo)


def extract_one(
    path: str | Path, args: argparse.Namespace, *, out_dir: str | Path | None = None, bvh: bool = False
) -> tuple[Extraction, Motion, list[Path]]:
    """Settings, outputs and the file checked; then extract and write."""
    export_command.resolve_rebuild(args)
    settings = o.settings(args)
    out = o.out_folder(out_dir)
    motion = o.read_one(path, args)
    source = motion.source or path
    outputs = [] if out is None else extraction_outputs(source, out, bvh=bvh)
    if bvh and motion.skeleton is None:
        raise SettingsError(f"{source}: marker data has no skeleton: --bvh needs a skeletal clip")
    if bvh and not motion.positions_known:
        raise SettingsError(f"{source}: --bvh writes bones, and these have no lengths; {NO_POSITIONS}")
    export_command.check(motion, args)
    with warnings.catch_warnings(record=True) as caught:
        # a --max-segment run whose keys are not proved optimal says so: one line, not a traceback-style warning
        warnings.simplefilter("always", CapNotCertifiedWarning)
        ex = extract(motion, settings, progress=o.progress(args, motion))
    for w in caught:
        if issubclass(w.category, CapNotCertifiedWarning):
            o.say(f"keyposes: warning: {source}: {w.message}")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    warn_big_budget(ex, motion)
    written = write_extraction(ex, motion, outputs) if outputs else []
    if getattr(args, "export", None):
        fields = export_command.write(motion, ex.result.keys, args)
        written.append(Path(fields["export"]))
    return ex, motion, written


def warn_big_budget(ex: Extraction, motion: Motion) -> None:
    """One line on stderr when an error budget keeps more than half the frames, naming the
    method (of :data:`HINT_METHODS`) that needs the fewest keys for it."""
    r = ex.result
    b = r.settings.budget
    if b.max_error is None or 2 * r.n_keys <= r.n_frames_used:
        return
    others = {m: n for m, n in keys_by_other_methods(ex, motion, HINT_METHODS).items() if n < r.n_keys}
    head = (
        f"warning: --max-error {b.max_error:g} ({b.measure}) keeps {r.n_keys} of {r.n_frames_used} frames with {r.key}"
    )
    if others:
        best = min(others, key=lambda m: others[m])
        tail = "; ".join(f"--method {m} needs {n}" for m, n in sorted(others.items(), key=lambda kv: kv[1]))
        o.say(f"keyposes: {head}; {tail} (try --method {best}, or a larger --max-error)")
    else:
        o.say(
            f"keyposes: {head}; neither {' nor '.join(m for m in HINT_METHODS if m != r.method)} needs fewer: "
            "the budget is near the clip's own noise; try a larger --max-error"
        )


def run(args: argparse.Namespace) -> int:
    ex, motion, written = extract_one(args.file, args, out_dir=args.out, bvh=args.bvh)
    if args.json:
        print(dumps(ex.result.to_json()))
    else:
        print(summary_line(ex.result))
        print(keys_line(ex.result, motion.meta))
    for p in written:
        o.say(f"wrote {p}")
    return 0


def demo(args: argparse.Namespace) -> int:
    ex, motion, written = extract_one(sample_path(), args, out_dir=args.out, bvh=True)
    print(summary_line(ex.result))
    print(keys_line(ex.result, motion.meta))
    for p in written:
        print(f"wrote {p}")
    return 0
