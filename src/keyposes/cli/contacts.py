"""``keyposes contacts``: the foot contact spans, jump apexes and holds of clips."""

from __future__ import annotations

import argparse
from typing import Any

from keyposes import contacts as c
from keyposes.cli import _options as o
from keyposes.errors import SettingsError
from keyposes.features import make_clip
from keyposes.outputs import dumps
from keyposes.settings import frame_range


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("contacts", help="foot contact spans, jump apexes and holds of clips")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="BVH, ASF/AMC (.amc beside its .asf) or C3D files, or folders of them")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object per file: source, floor_cm, contacts (spans per foot joint), "
                        "apexes, holds; frames in the file's numbering, both ends of a span included")
    o.add_reading(p)
    p.add_argument("--keep-reference-frame", action="store_true",
                   help="keep the converter's T-pose first frame (default: left out, as everywhere)")
    add_contact_options(p)
    p.set_defaults(func=run)


def add_contact_options(p: argparse.ArgumentParser) -> None:
    """The thresholds of contact detection (docs/contacts.md)."""
    g = p.add_argument_group("foot contacts (thresholds in cm and m/s, the same at any frame rate and unit)")
    g.add_argument("--floor-height", type=float, default=None, metavar="CM",
                   help="the floor's height along the up axis, cm (default: estimated per clip, the 5th "
                        "percentile of the lowest foot joint)")
    g.add_argument("--contact-height", type=float, default=c.DEFAULT_HEIGHT_CM, metavar="CM",
                   help="a foot joint lower than this above the floor (less its resting height) may be in "
                        "contact (default: %(default)s)")
    g.add_argument("--contact-speed", type=float, default=c.DEFAULT_SPEED_M_S, metavar="M/S",
                   help="a foot joint locks under this horizontal speed and is released over twice it "
                        "(default: %(default)s)")
    g.add_argument("--min-contact", type=int, default=c.DEFAULT_MIN_SPAN, metavar="FRAMES",
                   help="shortest contact span kept (default: %(default)s)")
    g.add_argument("--hold-frames", type=int, default=c.DEFAULT_HOLD_FRAMES, metavar="FRAMES",
                   help="shortest hold: every joint within 0.1 cm for this many frames (default: %(default)s)")


def contact_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`keyposes.contacts.detect_contacts` from the options,
    checked (one-line ``SettingsError``)."""
    opts = {"height_cm": args.contact_height, "speed_m_s": args.contact_speed, "min_span": args.min_contact,
            "floor_cm": args.floor_height, "hold_frames": args.hold_frames}
    for flag, v in (("--contact-height", opts["height_cm"]), ("--contact-speed", opts["speed_m_s"])):
        if not v > 0:
            raise SettingsError(f"{flag} must be > 0, got {v}")
    if opts["min_span"] < 1:
        raise SettingsError(f"--min-contact must be 1 frame or more, got {opts['min_span']}")
    if opts["hold_frames"] < 2:
        raise SettingsError(f"--hold-frames must be 2 or more, got {opts['hold_frames']}")
    return opts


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
