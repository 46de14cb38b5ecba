"""``keyposes convert``: BVH to BVH, or ASF + AMC to BVH."""

from __future__ import annotations

import argparse
from pathlib import Path

from keyposes.cli import _options as o
from keyposes.clip import NO_POSITIONS
from keyposes.errors import SettingsError
from keyposes.io import write


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("convert", help="BVH, ASF + AMC, FBX or AMASS .npz (with --body-model) to BVH")
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="a BVH file, an .asf and an .amc file, an FBX file, or an AMASS .npz (turned to y up)",
    )
    p.add_argument("-o", "--output", required=True, help="the BVH file to write (never one of the inputs)")
    o.add_reading(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    inputs = [Path(p) for p in args.inputs]
    if len(inputs) == 2 and {p.suffix.lower() for p in inputs} != {".asf", ".amc"}:
        raise SettingsError("two inputs must be an .asf skeleton and an .amc motion")
    if len(inputs) > 2:
        raise SettingsError("give one BVH file, or an .asf skeleton and an .amc motion")
    out = Path(args.output)
    if out.suffix.lower() != ".bvh":
        raise SettingsError(f"the output must be a .bvh file, got {out}")
    (motion,) = o.read_files(inputs, args)
    motion = o.cut(motion, args)
    if motion.skeleton is None:
        raise SettingsError(f"{motion.source}: marker data has no skeleton and cannot be written as BVH")
    if not motion.positions_known:
        raise SettingsError(f"{motion.source}: a BVH needs the bones' lengths; {NO_POSITIONS}")
    o.out_folder(out.parent)
    write(motion, out)
    o.say(f"wrote {out} ({motion.n_frames} frames, {motion.skeleton.n_joints} joints)")
    return 0
