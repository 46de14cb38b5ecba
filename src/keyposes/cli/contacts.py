"""``keyposes contacts``: the foot contact spans, jump apexes and holds of clips."""

from __future__ import annotations

import argparse
from typing import Any

from keyposes import contacts as c
from keyposes.cli import _options as o
from keyposes.cli._constraints import add_contact_detection, key_constraints
from keyposes.features import make_clip
from keyposes.outputs import dumps
from keyposes.settings import frame_range


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("contacts", help="foot contact spans, jump apexes and holds of clips")
    p.add_argument(
        "files", nargs="+", metavar="FILE", help="BVH, ASF/AMC (.amc beside its .asf) or C3D files, or folders of them"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object per file: source, floor_cm, contacts (spans per foot joint), "
        "apexes, holds; frames in the file's numbering, both ends of a span included",
    )
    o.add_reading(p)
    p.add_argument(
        "--keep-reference-frame",
        action="store_true",
        help="keep the converter's T-pose first frame (default: left out, as everywhere)",
    )
    add_contact_detection(p)
    p.set_defaults(func=run)


def contact_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`keyposes.contacts.detect_contacts` from the options,
    checked (one-line ``SettingsError`` naming the setting)."""
    return key_constraints(args).contact_options()


def _lines(source: str | None, found: c.Contacts, start: int) -> list[str]:
    if not found.has_feet:
        return [f"{source}: {found.note}"]
    d = found.to_json(source, start)
    out = [f"{source}: floor at {d['floor_cm']:.2f} cm (file numbering: frame 0 is the file's first frame)"]
    for name, spans in d["contacts"].items():
        text = ", ".join(f"{a}-{b}" for a, b in spans) or "none"
        out.append(f"  {name}: {len(spans)} contact spans: {text}")
    out.append(f"  jump apexes: {' '.join(map(str, d['apexes'])) or 'none'}")
    out.append(f"  holds: {', '.join(f'{a}-{b}' for a, b in d['holds']) or 'none'}")
    return out


def run(args: argparse.Namespace) -> int:
    opts = contact_options(args)
    records, lines = [], []
    for m in o.read_files(args.files, args):
        start, stop = frame_range(o.frames(args), m.n_frames)
        clip = make_clip(m, keep_reference_frame=args.keep_reference_frame, start=start, stop=stop)
        found = c.clip_contacts(clip, **opts)
        if not found.has_feet and args.json:
            o.say(f"keyposes: {m.source}: {found.note}")
        records.append(found.to_json(m.source, clip.start))
        lines.extend(_lines(m.source, found, clip.start))
    print(dumps(records) if args.json else "\n".join(lines))
    return 0
