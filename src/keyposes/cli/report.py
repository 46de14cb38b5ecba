"""``keyposes report``: one self-contained HTML report with figures and a skeleton player."""

from __future__ import annotations

import argparse
from pathlib import Path

from keyposes import plot, report
from keyposes.cli import _options as o
from keyposes.cli.compare import compare_files
from keyposes.errors import SettingsError
from keyposes.versions import versions


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="one self-contained HTML report with figures and a skeleton player")
    p.add_argument("files", nargs="+", metavar="FILE", help=o.FILE_HELP)
    p.add_argument("-o", "--output", required=True, help="the HTML file to write")
    p.add_argument(
        "--max-poses",
        type=int,
        default=plot.MAX_POSES,
        metavar="N",
        help="the key poses figure of each clip draws at most N keys, spread evenly over the whole clip "
        "(default: %(default)s)",
    )
    o.add_methods(p)
    o.add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.suffix.lower() not in (".html", ".htm"):
        raise SettingsError(f"the report must be an .html file, got {out}")
    if args.max_poses is not None and args.max_poses < 1:
        raise SettingsError(f"--max-poses must be 1 or more, got {args.max_poses}")
    plot.require()  # before any work: the figures are part of the report
    o.out_folder(out.parent)
    comparisons = compare_files(args.files, args, error_curves=True)
    settings = {k: v for k, v in vars(args).items() if k not in ("func", "files", "output")}
    report.write_report(comparisons, out, settings=settings, versions=versions(), max_poses=args.max_poses)
    o.say(f"wrote {out}")
    return 0
