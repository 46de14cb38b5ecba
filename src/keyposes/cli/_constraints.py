"""The command-line options of :class:`keyposes.key_constraints.KeyConstraints`: forced keys,
contact, apex and hold keys, the least spacing, the foot drift, and contact detection."""

from __future__ import annotations

import argparse

from keyposes import contacts as c
from keyposes.key_constraints import KeyConstraints, keys_from_record, parse_frames


def add_contact_detection(p: argparse.ArgumentParser) -> None:
    """The thresholds of contact detection (docs/contacts.md)."""
    g = p.add_argument_group(
        "foot contacts (thresholds in cm and m/s, the same at any frame rate and unit; docs/contacts.md)"
    )
    g.add_argument(
        "--floor-height",
        type=float,
        default=None,
        metavar="CM",
        help="the floor's height along the up axis, cm (default: estimated per clip, the 5th "
        "percentile of the lowest foot joint)",
    )
    g.add_argument(
        "--contact-height",
        type=float,
        default=c.DEFAULT_HEIGHT_CM,
        metavar="CM",
        help="a foot joint lower than this above the floor (less its resting height) may be in "
        "contact (default: %(default)s)",
    )
    g.add_argument(
        "--contact-speed",
        type=float,
        default=c.DEFAULT_SPEED_M_S,
        metavar="M/S",
        help="a foot joint locks under this horizontal speed and is released over twice it (default: %(default)s)",
    )
    g.add_argument(
        "--min-contact",
        type=int,
        default=c.DEFAULT_MIN_SPAN,
        metavar="FRAMES",
        help="shortest contact span kept (default: %(default)s)",
    )
    g.add_argument(
        "--hold-frames",
        type=int,
        default=c.DEFAULT_HOLD_FRAMES,
        metavar="FRAMES",
        help="shortest hold: every joint within 0.1 cm for this many frames (default: %(default)s)",
    )


def add_key_constraints(p: argparse.ArgumentParser) -> None:
    """Forced keys and the animator's limits, for every method (docs/contacts.md)."""
    g = p.add_argument_group("keys every method must hold, and limits beside the budget (docs/contacts.md)")
    g.add_argument(
        "--force-keys",
        default=None,
        metavar="FRAMES",
        help="file frames that must be keys, comma-separated, e.g. 0,120,240 (file numbering)",
    )
    g.add_argument(
        "--force-keys-from",
        default=None,
        metavar="FILE.json",
        help="the keys of another record (.keys.json) must be keys",
    )
    g.add_argument("--contact-keys", action="store_true", help="a key at every foot contact onset and release")
    g.add_argument("--apex-keys", action="store_true", help="a key at every jump apex")
    g.add_argument(
        "--hold-keys", action="store_true", help="both ends of every hold (every joint still), so that it stays still"
    )
    g.add_argument(
        "--min-spacing", type=int, default=None, metavar="FRAMES", help="no two keys closer than this many frames"
    )
    g.add_argument(
        "--foot-drift",
        type=float,
        default=None,
        metavar="CM",
        help="with --method optimal and a cm budget: on every frame of a contact span, that foot "
        "joint within CM of the original, beside the budget for every joint (the fewest keys "
        "under both, exactly)",
    )
    add_contact_detection(p)


def key_constraints(args: argparse.Namespace) -> KeyConstraints:
    """The :class:`KeyConstraints` of the options (checked there: one-line ``SettingsError``)."""
    forced: tuple[int, ...] = ()
    if getattr(args, "force_keys", None):
        forced += parse_frames(args.force_keys)
    if getattr(args, "force_keys_from", None):
        forced += keys_from_record(args.force_keys_from)
    return KeyConstraints(
        force_keys=forced,
        contact_keys=bool(getattr(args, "contact_keys", False)),
        apex_keys=bool(getattr(args, "apex_keys", False)),
        hold_keys=bool(getattr(args, "hold_keys", False)),
        min_spacing=getattr(args, "min_spacing", None),
        foot_drift=getattr(args, "foot_drift", None),
        floor_height=args.floor_height,
        contact_height=args.contact_height,
        contact_speed=args.contact_speed,
        min_contact=args.min_contact,
        hold_frames=args.hold_frames,
    )
