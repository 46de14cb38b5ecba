"""``keyposes plot``: the paper's figures for a clip (or several, for compression and mae)."""

from __future__ import annotations

import argparse
from pathlib import Path

from keyposes import plot
from keyposes.cli import _options as o
from keyposes.cli.compare import compare_files
from keyposes.cli.extract import extract_one
from keyposes.errors import SettingsError

#: Figures of several methods (a comparison); the others draw one extraction.
COMPARISON_KINDS = ("errors", "compression", "mae")


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="the paper's figures for a clip (or several, for compression and mae)")
    p.add_argument("files", nargs="+", metavar="FILE", help=o.FILE_HELP)
    p.add_argument("--kind", required=True, choices=tuple(plot.KINDS), help="which figure")
    p.add_argument("-o", "--output", required=True, help=f"image file: {', '.join(plot.SAVE_FORMATS)}")
    p.add_argument(
        "--max-poses",
        type=int,
        default=plot.MAX_POSES,
        metavar="N",
        help="the poses figure draws at most N keys, spread evenly over the whole clip (default: %(default)s)",
    )
    o.add_extract_options(p)
    o.add_methods(p, what="methods for the errors, compression and mae figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.suffix.lower() not in plot.SAVE_FORMATS:
        raise SettingsError(f"the figure must be a {', '.join(plot.SAVE_FORMATS)} file, got {out}")
    if args.max_poses < 1:
        raise SettingsError(f"--max-poses must be 1 or more, got {args.max_poses}")
    plot.require()  # before any work: one line naming what to install
    o.out_folder(out.parent)
    kind = args.kind
    if kind == "errors" and len(args.files) != 1:
        raise SettingsError("--kind errors draws one clip; give one file (compression and mae take several)")
    if kind in COMPARISON_KINDS:
        comparisons = compare_files(args.files, args, error_curves=(kind == "errors"))
        if kind == "errors":
            c = comparisons[0]
            # a method on an embedding (the paper's) leads, as in the report; else the first asked for
            lead = next((ex for ex in c.results.values() if ex.result.embedding), None)
            fig = plot.KINDS["errors"](lead or next(iter(c.results.values())), comparison=c)
        else:
            fig = plot.KINDS[kind](comparisons)
    else:
        if len(args.files) != 1:
            raise SettingsError(f"--kind {kind} draws one clip; give one file")
        ex, _, _ = extract_one(args.files[0], args)
        fig = plot.plot_poses(ex, max_poses=args.max_poses) if kind == "poses" else plot.KINDS[kind](ex)
    plot.save(fig, out)
    o.say(f"wrote {out}")
    return 0
