"""``keyposes info``: what is in motion files."""

from __future__ import annotations

import argparse

from keyposes.cli import _options as o
from keyposes.outputs import dumps, info_line
from keyposes.settings import frame_range


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="what is in motion files")
    p.add_argument(
        "files",
        nargs="+",
        metavar="FILE",
        help="BVH, ASF/AMC (.amc beside its .asf), C3D or FBX files, or folders of them",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list, one object per file")
    o.add_reading(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    summaries = []
    for m in o.read_files(args.files, args):
        s = o.cut(m, args).summary()
        if args.frames is not None:  # what --frames kept, in the file's numbering
            first, _ = frame_range(o.frames(args), m.n_frames)
            s["frames"] = [first or 0, (first or 0) + s["n_frames"] - 1]
        summaries.append(s)
    print(dumps(summaries) if args.json else "\n".join(info_line(s) for s in summaries))
    return 0
