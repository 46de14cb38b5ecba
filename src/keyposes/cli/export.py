"""``keyposes export``: the key poses of one clip as keys in a glTF 2.0, USD or FBX file.

The same extract options pick the keys (``--method``, ``--keys``/``--rate``/``--max-error``,
...); ``keyposes extract ... --export OUT`` does the same in one run with the other outputs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from keyposes.cli import _options as o
from keyposes.exporters import EXPORT_SUFFIXES, INTERPOLATIONS, TARGETS, check_export, export, rebuild_for
from keyposes.motion import Motion
from keyposes.outputs import dumps, summary_line
from keyposes.pipeline import extract

__all__ = ["add", "add_export_options", "resolve_rebuild", "run"]


def add_export_options(p: argparse.ArgumentParser, *, required: bool) -> None:
    """``-o/--output OUT`` (``keyposes export``) or ``--export OUT`` (``keyposes extract``), and
    ``--interpolation``; both store the target in ``args.export``."""
    kinds = ", ".join(EXPORT_SUFFIXES)
    if required:
        p.add_argument(
            "-o",
            "--output",
            dest="export",
            required=True,
            metavar="OUT",
            help=f"file to write the key poses to ({kinds})",
        )
    else:
        p.add_argument(
            "--export", default=None, metavar="OUT", help=f"also write the key poses as keys to OUT ({kinds})"
        )
    p.add_argument(
        "--interpolation",
        choices=INTERPOLATIONS,
        default="linear",
        help="between keys: linear (plays exactly the rebuild keyposes measures for --target; default) "
        "or cubic (glTF CUBICSPLINE, tangents fitted to the frames between keys; the errors in cm and "
        "a cm --max-error are then those of cubic keys: with --method optimal, the fewest cubic keys)",
    )
    p.add_argument(
        "--target",
        choices=TARGETS,
        default="spec",
        help="who plays the file: spec (an engine that follows the glTF specification: slerp; default) "
        "or blender (its glTF and FBX importers play quaternion keys as nlerp): chooses the default "
        "--rebuild (for an .fbx and spec: euler, as FBX plays its Euler curves), so that the errors "
        "and a --max-error budget hold where the keys are played",
    )
    p.add_argument(
        "--usd-end-joints",
        action="store_true",
        help="USD: also write a leaf joint <joint>_end per End Site (importers make bones and "
        "F-curves of them; default: the file's joints only)",
    )
    # None: not given, resolved from --target by resolve_rebuild (or _options.settings)
    p.set_defaults(rebuild=None)


def resolve_rebuild(args: argparse.Namespace) -> None:
    """``args.rebuild`` from ``--target`` and the export's type where ``--rebuild`` was not given
    (nlerp for Blender, euler for an FBX elsewhere, slerp else)."""
    if getattr(args, "rebuild", "slerp") is None:
        out = getattr(args, "export", None)
        args.rebuild = rebuild_for(getattr(args, "target", "spec"), Path(out).suffix if out else "")


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="the key poses of one clip as keys in glTF 2.0 (.glb/.gltf), USD or FBX")
    p.add_argument("file", metavar="FILE", help=o.FILE_HELP)
    o.add_extract_options(p)
    add_export_options(p, required=True)
    p.add_argument("--json", action="store_true", help="print the keys record and the export's fields as JSON")
    p.set_defaults(func=run)


def check(motion: Motion, args: argparse.Namespace) -> None:
    """Refuse an impossible export target before any work (no-op without one)."""
    if getattr(args, "export", None):
        check_export(motion, args.export, interpolation=args.interpolation, target=args.target)


def write(motion: Motion, keys, args: argparse.Namespace) -> dict:
    """Write the export for ``keys`` (file frame numbers); the fields to report.

    An FBX plays its Euler curves (keyposes' euler rebuild): where that is over a
    ``--max-error`` budget on the largest joint error (keys chosen with another ``--rebuild``),
    a one-line warning says so and how to choose keys that hold in FBX.
    """
    fields = export(
        motion,
        keys,
        args.export,
        interpolation=args.interpolation,
        target=args.target,
        usd_end_joints=getattr(args, "usd_end_joints", False),
    )
    if "warning" in fields:
        o.say(f"keyposes: warning: {fields['export']}: {fields['warning']}")
    budget = getattr(args, "max_error", None)
    if (
        fields["export_format"] == "fbx"
        and budget is not None
        and getattr(args, "error_measure", "position_max_cm") == "position_max_cm"
        and fields["played_position_max_cm"] > budget * (1 + 1e-9)
    ):
        o.say(
            f"keyposes: warning: {fields['export']}: FBX plays each Euler curve on its own: "
            f"{fields['played_position_max_cm']:.4g} cm max, over the {budget:g} cm budget the keys were "
            f"chosen for (--rebuild {args.rebuild}); choose them with --rebuild euler (the default for .fbx) "
            "for FBX"
        )
    return fields


def run(args: argparse.Namespace) -> int:
    resolve_rebuild(args)
    settings = o.settings(args)
    motion = o.read_one(args.file, args)
    check(motion, args)
    ex = extract(motion, settings, progress=o.progress(args, motion))
    fields = write(motion, ex.result.keys, args)
    if args.json:
        print(dumps({**ex.result.to_json(), "export": fields}))
    else:
        print(summary_line(ex.result))
        o.say(
            f"wrote {fields['export']}: {fields['n_keys']} keys ({fields['stored_floats']} floats), "
            f"{fields['interpolation']}; played error ({fields['played_rebuild']}, as "
            f"{'the glTF specification' if fields['interpolation'] == 'cubic' else fields['target']} plays it) "
            f"{fields['played_position_max_cm']:.4g} cm max, "
            f"{fields['played_position_mean_cm']:.3g} cm mean"
        )
    return 0
