"""What the commands share: option groups, Settings from the options, reading, progress.

The option groups of the selectors and the embeddings are built from their declared tables
(``Selector.options``, ``Embedding.options``: :class:`keyposes.options.Option` rows with a
``flag``), never listed here: a new option, selector or embedding reaches ``--help``, extract,
compare and batch without an edit in ``cli/``.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from keyposes.budget import Budget
from keyposes.cli._constraints import add_key_constraints, key_constraints
from keyposes.clip import FEATURES
from keyposes.comparison import DEFAULT_METHODS, method_names
from keyposes.embedding import EMBEDDINGS, embedding
from keyposes.embedding.progress import TsneProgress
from keyposes.errors import SettingsError
from keyposes.features import frames_used
from keyposes.io import read_all
from keyposes.metrics import MEASURES
from keyposes.motion import Motion
from keyposes.options import Option
from keyposes.selection import SELECTORS
from keyposes.settings import REBUILDS, Settings, check_frames, frame_range
from keyposes.units import UNITS

FILE_HELP = (
    "a BVH file, an .amc file (with its .asf beside it), a C3D file, an FBX file or an AMASS .npz; a folder "
    "stands for every such file under it (keyposes' own .rebuilt.bvh outputs left out)"
)


def say(*parts: object) -> None:
    print(*parts, file=sys.stderr)


def split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def check_list(text: str, choices: Sequence[str], option: str) -> list[str]:
    items = split(text)
    if not items:
        raise SettingsError(f"{option} needs at least one of: {', '.join(choices)}")
    unknown = [i for i in items if i not in choices]
    if unknown:
        raise SettingsError(f"{option}: unknown {', '.join(map(repr, unknown))}; choose from {', '.join(choices)}")
    return items


def reading(args: argparse.Namespace) -> dict[str, Any]:
    """The reading options of :func:`keyposes.io.read`, from the command line."""
    options = {
        "asf": getattr(args, "asf", None),
        "length_unit": getattr(args, "length_unit", None),
        "allow_truncated": getattr(args, "allow_truncated", False),
        "body_model": getattr(args, "body_model", None),
    }
    if getattr(args, "take", None) is not None:  # FBX only; absent otherwise (batch manifests stay as they were)
        options["take"] = args.take
    return options


def expand_inputs(paths: Sequence[str | Path]) -> list[Path]:
    """``paths`` with every folder replaced by the clips under it, by the one rule of the whole
    program (:func:`keyposes.batch.files.find_inputs`: recursively, sorted, the suffixes of
    ``MOTION_SUFFIXES``, keyposes' own outputs such as ``*.rebuilt.bvh`` left out).

    A file given by name is kept as it is (so a wrong one still gets its one-line error);
    a folder with no clip is a ``SettingsError``.
    """
    from keyposes.batch.files import MOTION_SUFFIXES, find_inputs

    out: list[Path] = []
    for p in map(Path, paths):
        if not p.is_dir():
            out.append(p)
            continue
        found = find_inputs([p]).files
        if not found:
            raise SettingsError(f"{p}: a folder with no motion files ({', '.join(MOTION_SUFFIXES)}) under it")
        out.extend(found)
    return out


def read_files(paths: Sequence[str | Path], args: argparse.Namespace) -> list[Motion]:
    """Every clip read before any is processed (folders expanded by :func:`expand_inputs`);
    a truncated file's warning is one line."""
    paths = expand_inputs(paths)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        motions = read_all(paths, **reading(args))
    for w in caught:
        say(f"keyposes: warning: {w.message}")
    return motions


def read_one(path: str | Path, args: argparse.Namespace) -> Motion:
    """The one clip a single-clip command works on (a folder must hold exactly one)."""
    motions = read_files([path], args)
    if len(motions) != 1:
        raise SettingsError(f"{path}: holds {len(motions)} clips; this command takes one (use keyposes batch for many)")
    return motions[0]


def out_folder(out_dir: str | Path | None) -> Path | None:
    """Make ``out_dir`` (if given) before any work, or say in one line why it cannot be."""
    if out_dir is None:
        return None
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise SettingsError(f"--out {out_dir}: is a file; give a folder for the outputs")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot make the output folder: {exc.strerror}", str(out_dir)) from None
    return out_dir


def frames(args: argparse.Namespace) -> tuple[int | None, int | None] | None:
    """``--frames A:B`` as (first, last) file frames, or ``None``."""
    text = getattr(args, "frames", None)
    return None if text is None else check_frames(text)


def cut(motion: Motion, args: argparse.Namespace) -> Motion:
    """``motion`` cut to ``--frames`` (for ``info`` and ``convert``, which keep no numbering)."""
    start, stop = frame_range(frames(args), motion.n_frames)
    if start is None and stop is None:
        return motion
    return motion.frames(start or 0, motion.n_frames if stop is None else stop)


def budget(args: argparse.Namespace) -> Budget:
    return Budget(n_keys=args.keys, key_rate=args.rate, max_error=args.max_error, measure=args.error_measure)


def flagged(tables: Sequence[Sequence[Option]]) -> dict[str, Option]:
    """``{flag: option}`` of the options with a command-line flag, each flag once; ``ValueError``
    when two tables give one flag to options that differ in name or kind."""
    out: dict[str, Option] = {}
    for rows in tables:
        for o in rows:
            if o.flag is None:
                continue
            first = out.setdefault(o.flag, o)
            if (first.name, first.cli_kind or first.kind) != (o.name, o.cli_kind or o.kind):
                raise ValueError(f"{o.flag} is declared for two different options ({first.name}, {o.name})")
    return out


def selector_flags() -> dict[str, Option]:
    """The flagged options of every selector (``{flag: option}``)."""
    return flagged([e.options for e in SELECTORS.values()])


def embedding_flags() -> dict[str, Option]:
    """The flagged options of every embedding (``{flag: option}``)."""
    return flagged([e.options for e in EMBEDDINGS.values()])


def option_dests() -> tuple[str, ...]:
    """The argparse destinations of every declared option (each option's name)."""
    return tuple(dict.fromkeys(o.name for o in (*selector_flags().values(), *embedding_flags().values())))


def _given(args: argparse.Namespace, flags: dict[str, Option]) -> dict[str, Any]:
    """The options given on the command line, as the tables' values."""
    opts: dict[str, Any] = {}
    for flag, o in flags.items():
        value = getattr(args, o.name, None)
        if value is None or value is False:
            continue
        if o.from_cli is not None:
            value = o.from_cli(value)
        elif o.kind == "list":
            value = tuple(check_list(value, o.choices, flag))
        opts[o.name] = value
    return opts


def embedding_options(args: argparse.Namespace) -> dict[str, Any]:
    return _given(args, embedding_flags())


def selector_options(args: argparse.Namespace) -> dict[str, Any]:
    return _given(args, selector_flags())


def settings(args: argparse.Namespace, **changes: Any) -> Settings:
    """The :class:`Settings` of an ``extract``-like command (checked before any file is read).
    ``--rebuild`` not given where ``--target`` is (``export``, ``extract --export``): the rebuild
    the target plays (nlerp for Blender, euler for an FBX elsewhere)."""
    rebuild = args.rebuild
    if rebuild is None:
        from keyposes.exporters import rebuild_for

        out = getattr(args, "export", None)
        rebuild = rebuild_for(getattr(args, "target", "spec"), Path(out).suffix if out else "")
    values: dict[str, Any] = dict(
        method=getattr(args, "method", Settings.method),
        embedding=getattr(args, "embedding", Settings.embedding),
        features=args.features,
        budget=budget(args),
        rebuild=rebuild,
        interpolation=getattr(args, "interpolation", "linear"),
        keep_reference_frame=args.keep_reference_frame,
        random_state=args.random_state,
        embedding_options=embedding_options(args),
        selector_options=selector_options(args),
        frames=frames(args),
        constraints=key_constraints(args),
    )
    values.update(changes)
    return Settings(**values)


def compare_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The arguments of :func:`keyposes.compare` (checked before any file is read)."""
    methods = check_list(args.methods, tuple(SELECTORS), "--methods")
    embeds = any("embedding" in SELECTORS[m].needs for m in methods)
    embeddings = check_list(args.embeddings, tuple(EMBEDDINGS), "--embeddings") if embeds else []
    base = settings(args, method=Settings.method, embedding=embeddings[0] if embeddings else Settings.embedding)
    b = base.budget
    if args.keys_from is not None:
        if any(v is not None for v in (b.n_keys, b.key_rate, b.max_error)):
            raise SettingsError("give --keys-from or one of --keys, --rate and --max-error, not both")
        names = method_names(methods, embeddings) + [m for m in methods if "embedding" in SELECTORS[m].needs]
        if args.keys_from not in names:
            raise SettingsError(f"--keys-from {args.keys_from!r} is not among the methods compared: {', '.join(names)}")
    return dict(settings=base, methods=methods, embeddings=embeddings, keys_from=args.keys_from)


def progress(args: argparse.Namespace, motion: Motion) -> TsneProgress | None:
    """The t-SNE estimate and bar on stderr for ``motion``'s frames used: shown on a terminal,
    or always with ``--progress``; never with ``--quiet``."""
    if args.quiet:
        return None
    try:
        start, stop = frame_range(check_frames(args.frames) if getattr(args, "frames", None) else None, motion.n_frames)
        lo, hi = frames_used(
            motion, keep_reference_frame=getattr(args, "keep_reference_frame", False), start=start, stop=stop
        )
        n_frames: int | None = hi - lo
    except ValueError:  # refused, in its own words, by the extraction itself
        n_frames = None
    if n_frames is not None and embedding(getattr(args, "embedding", Settings.embedding)).subsamples:
        # the estimate and bar are about the frames t-SNE embeds, not the frames used
        from keyposes.embedding.subsample import frames_embedded

        n_frames = frames_embedded(n_frames, embedding_options(args))
    return TsneProgress(
        Path(motion.source or "clip").name,
        n_frames=n_frames,
        enabled=True if getattr(args, "progress", False) else None,
    )


# ---------------------------------------------------------------- option groups
def add_reading(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--length-unit",
        default=None,
        metavar="UNIT",
        help=f"length unit of the file: {', '.join(UNITS)}, or centimetres per unit as a number "
        "(default: detected from the skeleton's height)",
    )
    p.add_argument(
        "--asf",
        default=None,
        metavar="SKELETON",
        help="the .asf skeleton of the .amc files given (default: the .asf beside each .amc)",
    )
    p.add_argument(
        "--body-model",
        default=None,
        metavar="MODEL",
        help="AMASS .npz motions: your SMPL / SMPL+H / SMPL-X model file of the same layout (.npz, or a "
        ".pkl without chumpy), which gives the bones their lengths (default: none, so keys are chosen "
        "in rotation space and no joint position error is reported)",
    )
    p.add_argument(
        "--allow-truncated",
        action="store_true",
        help="read the motion lines a BVH file has when it has fewer than its Frames: line "
        "declares, with a warning (default: an error)",
    )
    p.add_argument(
        "--take",
        default=None,
        metavar="NAME",
        help="FBX: the take (animation stack) to read, by name; keyposes info lists them (default: the "
        "longest take that animates the skeleton)",
    )
    p.add_argument(
        "--frames",
        default=None,
        metavar="A:B",
        help="work on file frames A to B only (inclusive, in the file numbering keyposes prints; "
        "A: or :B leave one end open); keys and frames stay in the file's numbering "
        "(default: the whole clip)",
    )


def add_common(p: argparse.ArgumentParser) -> None:
    d = Settings()
    add_reading(p)
    p.add_argument(
        "--features",
        default=d.features,
        choices=FEATURES,
        help="what is embedded: the file's channels (the paper's), joint positions in cm, or joint "
        "quaternions (default: %(default)s)",
    )
    p.add_argument(
        "--rebuild",
        default=d.rebuild,
        choices=REBUILDS,
        help="how joint positions (errors in cm, budgets in cm, rebuilt BVH) are rebuilt from the keys, as "
        "the target plays them: slerp of joint rotations (glTF engines, USD), nlerp (Blender's "
        "quaternion curves), euler = linear interpolation of the channels (Euler curves; 'linear' is "
        "its older name); channel errors always use the paper's linear rebuild (default: "
        f"{d.rebuild}; with --export or keyposes export, the target's: nlerp for --target blender, "
        "euler for an .fbx)",
    )
    p.add_argument(
        "--random-state",
        type=int,
        default=d.random_state,
        metavar="S",
        help="seed of the t-SNE embedding (default: %(default)s)",
    )
    p.add_argument(
        "--keep-reference-frame",
        action="store_true",
        help="keep the converter's T-pose first frame (default: left out, as in the paper)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    p.add_argument(
        "--progress",
        action="store_true",
        help="show progress on stderr (the t-SNE estimate and bar; batch: the clips done) even when "
        "stderr is not a terminal",
    )
    p.add_argument(
        "--keys", type=int, default=None, metavar="N", help="number of key frames (default: the method's own)"
    )
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="R",
        help="number of key frames as a fraction of the frames used, e.g. 0.04",
    )
    p.add_argument(
        "--max-error",
        type=float,
        default=None,
        metavar="E",
        help="the fewest keys whose --error-measure stays within E (cm for position measures). "
        "EXACT with --method optimal for position_max_cm (the default: every joint on every "
        "frame within E cm of the clip played back, and no smaller set of keys does it) and "
        "for max_abs; otherwise found by bisecting the count: the keys meet E and one key "
        "fewer did not, but where a method's error does not fall steadily with the count "
        "(p99, mean, and most methods) a smaller count may also meet E",
    )
    p.add_argument(
        "--error-measure",
        default=d.budget.measure,
        choices=MEASURES,
        help="the error --max-error limits (default: %(default)s)",
    )
    add_key_constraints(p)
    done: set[str] = set()
    for entry in EMBEDDINGS.values():
        title = f"{entry.label} settings" + (f" ({entry.summary})" if entry.summary else "")
        _add_group(p, title, entry.options, done)


def _default_text(o: Option) -> str:
    if o.default is None:
        return "none"
    if isinstance(o.default, tuple):
        return ",".join(map(str, o.default)) or "none"
    return f"{o.default:g}" if isinstance(o.default, float) else str(o.default)


def _add_group(p: argparse.ArgumentParser, title: str, rows: Sequence[Option], done: set[str]) -> None:
    """One option group from a table: every option with a flag not already on the parser."""
    rows = [o for o in rows if o.flag is not None and o.flag not in done]
    if not rows:
        return
    g = p.add_argument_group(title)
    for o in rows:
        assert o.flag is not None
        done.add(o.flag)
        kind = o.cli_kind or o.kind
        text = (o.flag_help or o.help).replace("%", "%%")
        if kind == "bool":
            g.add_argument(o.flag, dest=o.name, action="store_true", default=None, help=text)
            continue
        if kind == "list":
            text += f", comma-separated: {', '.join(map(str, o.choices))}"
        default = _default_text(o)
        unit = f" {o.unit}" if o.unit and o.default is not None and kind == o.kind else ""
        kw: dict[str, Any] = {
            "dest": o.name,
            "default": None,
            "metavar": o.metavar,
            "help": f"{text} (default: {default}{unit})",
        }
        if kind == "choice":
            kw["choices"] = o.choices
        elif kind in ("float", "int"):
            kw["type"] = {"float": float, "int": int}[kind]
        g.add_argument(o.flag, **kw)


def add_extract_options(p: argparse.ArgumentParser) -> None:
    d = Settings()
    p.add_argument(
        "--method",
        default=d.method,
        choices=tuple(SELECTORS),
        help="selection method (default: %(default)s, the paper's characteristic curves)",
    )
    p.add_argument(
        "--embedding",
        default=d.embedding,
        choices=tuple(EMBEDDINGS),
        help="embedding for the methods that embed the frames, e.g. curves (default: %(default)s)",
    )
    done: set[str] = set()
    for name, entry in SELECTORS.items():
        _add_group(p, f"{name} method" + (f" ({entry.summary})" if entry.summary else ""), entry.options, done)
    add_common(p)


def add_methods(p: argparse.ArgumentParser, *, what: str = "methods to compare") -> None:
    p.add_argument(
        "--methods", default=",".join(DEFAULT_METHODS), help=f"{what}, comma-separated (default: %(default)s)"
    )
    p.add_argument(
        "--embeddings",
        default=Settings.embedding,
        help=f"embeddings for the methods that embed, comma-separated: {', '.join(EMBEDDINGS)} (default: %(default)s)",
    )
    p.add_argument(
        "--keys-from",
        default=None,
        metavar="METHOD",
        help="use the count this method chooses itself (default: the first method, the paper's curves)",
    )
