"""``keyposes batch``: every clip in folders or lists of files, on supervised local processes
or Dask; resumable, with its settings from the command line or a file.

Settings from ``--config FILE`` (a TOML file of :meth:`Settings.from_toml` form with an
optional ``[reading]`` table, or a run's ``manifest.json``) are the base; an option given on
the command line as well **overrides** the file's value (a count, rate or error limit given
replaces the file's, since they exclude each other). The manifest records what was run.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from keyposes.cli import _options as o
from keyposes.errors import SettingsError
from keyposes.settings import Settings

if TYPE_CHECKING:
    from keyposes.batch.records import Record

#: The options that make a run's settings (with every selector's and embedding's declared
#: options, :func:`_setting_dests`) and its reading options; argparse is told to leave them out
#: when not given, so that a given one can override --config, and their real defaults are kept.
_SETTINGS = (
    "method",
    "embedding",
    "features",
    "rebuild",
    "random_state",
    "keep_reference_frame",
    "keys",
    "rate",
    "max_error",
    "error_measure",
)
_READING_DESTS = ("length_unit", "asf", "allow_truncated", "take")
_BUDGET = {"keys": "n_keys", "rate": "key_rate", "max_error": "max_error"}
_DEFAULTS: dict[str, Any] = {}


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("batch", help="every clip in folders or lists of files, on local processes or a Dask cluster")
    p.add_argument(
        "paths", nargs="+", metavar="PATH", help="files, or folders searched for .bvh, .c3d, .fbx and .amc files"
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="the run's folder: manifest.json, one .keys.json per clip (mirroring the input folders), "
        "records.jsonl, summary.json and summary.csv",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="supervised worker processes, or Dask workers with --dask local (default: %(default)s)",
    )
    p.add_argument(
        "--dask",
        default=None,
        metavar="SCHEDULER",
        help="run on Dask: 'local' for a local cluster of --jobs workers, or a scheduler address "
        "such as tcp://10.0.0.1:8786 (needs keyposes[dask])",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="settings from a TOML file (with an optional [reading] table) or a run's manifest.json; "
        "options given on the command line override it",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip clips whose records in --out are complete for the same input (SHA-256) and settings",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a run with other settings in --out (its records are deleted first)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="seconds a clip may take on a local worker before it is killed and recorded as a time-out",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    o.add_extract_options(p)
    dests = (*_SETTINGS, *o.option_dests(), *_READING_DESTS)
    for action in p._actions:
        if action.dest in dests:
            _DEFAULTS[action.dest] = action.default
            if action.help and "%(default)" in action.help:
                # --help formats "%(default)s" from action.default, which is SUPPRESS from here
                # on: write the real default into the text (a "%" in it escaped for argparse).
                shown = str(action.default).replace("%", "%%")
                action.help = action.help.replace("%(default)s", shown).replace("%(default)r", repr(shown))
            action.default = argparse.SUPPRESS
    p.set_defaults(func=run)


def _load_config(path: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(Settings.to_dict() form, reading options)`` of a TOML file or a manifest."""
    p = Path(path)
    try:
        if p.suffix.lower() == ".json":
            data = json.loads(p.read_text())
            if not isinstance(data, dict) or "settings" not in data:
                raise SettingsError(f"--config {p}: a .json config must be a batch manifest.json")
            return dict(data["settings"]), dict(data.get("reading") or {})
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise SettingsError(f"--config {p}: no such file") from None
    except (tomllib.TOMLDecodeError, ValueError) as exc:
        raise SettingsError(f"--config {p}: {exc}") from None
    reading = data.pop("reading", {})
    unknown = sorted(set(reading) - set(_READING_DESTS)) if isinstance(reading, dict) else ["(not a table)"]
    if unknown:
        raise SettingsError(
            f"--config {p}: unknown [reading] option(s) {', '.join(unknown)}; known: {', '.join(_READING_DESTS)}"
        )
    try:
        base = Settings.from_dict(data).to_dict()
    except (SettingsError, TypeError) as exc:
        raise SettingsError(f"--config {p}: {exc}") from None
    return base, dict(reading)


def settings_and_reading(args: argparse.Namespace) -> tuple[Settings, dict[str, Any]]:
    """The run's settings: the command line's, or ``--config``'s with the options given overriding."""
    given = {d for d in _DEFAULTS if hasattr(args, d)}
    for dest, value in _DEFAULTS.items():
        if not hasattr(args, dest):
            setattr(args, dest, value)
    if args.config is None:
        return o.settings(args), o.reading(args)
    d, reading = _load_config(args.config)
    for name in {"method", "embedding", "features", "rebuild", "random_state", "keep_reference_frame"} & given:
        d[name] = getattr(args, name)
    budget = dict(d.get("budget") or {})
    if given & set(_BUDGET):
        budget.update({field: getattr(args, dest) for dest, field in _BUDGET.items()})
    if "error_measure" in given:
        budget["measure"] = args.error_measure
    d["budget"] = budget
    emb = dict(d.get("embedding_options") or {})
    emb.update({k: v for k, v in o.embedding_options(args).items() if k in given})
    d["embedding_options"] = emb
    d["selector_options"] = {**dict(d.get("selector_options") or {}), **o.selector_options(args)}
    reading = {**{k: None for k in ("asf", "length_unit")}, "allow_truncated": False, **reading}
    reading.update({k: v for k, v in o.reading(args).items() if k in given})
    try:
        return Settings.from_dict(d), reading
    except TypeError as exc:
        raise SettingsError(f"--config {args.config}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    from keyposes.batch import find_inputs, run_batch
    from keyposes.batch.summary import summary_lines

    settings, reading = settings_and_reading(args)
    if args.jobs < 1:
        raise SettingsError(f"--jobs must be at least 1, got {args.jobs}")
    inputs = find_inputs(args.paths)
    if not inputs.files and not args.resume:
        raise SettingsError("no motion files (.bvh, .c3d, .fbx, .amc) found in " + ", ".join(args.paths))
    if settings.budget.n_keys is not None and not args.quiet:
        # a fixed count may not fit every clip; say so once, before the run
        o.say("note: --keys is one count for every clip; --rate scales with each clip's length")
    out_dir = o.out_folder(args.out)
    assert out_dir is not None
    show = args.progress or (not args.quiet and sys.stderr.isatty())
    bar: Any = None
    tally = {"done": 0, "failed": 0, "skipped": 0}

    def start(n_tasks: int, n_passed: int) -> None:
        nonlocal bar
        from tqdm import tqdm

        bar = tqdm(total=n_tasks, file=sys.stderr, disable=not show, unit="clip", desc="batch", dynamic_ncols=True)
        bar.set_postfix(tally)

    def record(rec: Record) -> None:
        status = rec.status
        key = {"ok": "done", "failed": "failed"}.get(status, "skipped")
        tally[key] += 1
        if bar is not None:
            if status in ("ok", "failed"):
                bar.update(1)
            bar.set_postfix(tally, refresh=False)

    try:
        # SIGTERM stops the run the way Ctrl-C does: a consistent folder, marked interrupted
        run_ = run_batch(
            inputs,
            settings,
            out_dir,
            reading=reading,
            jobs=args.jobs,
            scheduler=args.dask,
            resume=args.resume,
            overwrite=args.overwrite,
            timeout=args.timeout,
            on_record=record,
            on_start=start,
            stop_signals=(signal.SIGINT, signal.SIGTERM),
        )
    finally:
        if bar is not None:
            bar.close()
    s = run_.summary
    if args.json:
        from keyposes.outputs import dumps

        print(dumps(s))
    else:
        for line in summary_lines(s):
            print(line)
        print(f"wrote {out_dir / 'summary.json'}, summary.csv, records.jsonl and manifest.json")
    if run_.interrupted:
        o.say("keyposes: interrupted; the folder is consistent: rerun with --resume to finish")
        return 130
    return 1 if s["n_failed"] else 0
