"""The files of a batch run: which inputs are clips (and why the others are skipped), where
each record goes, the content hash of each input, the output folder's manifest and its
leftover temporary files.

Nothing here reads motion: it decides, from names and ``stat``, what the workers will read.
A path is never opened unless it is a regular file, so a named pipe cannot block the run.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from keyposes.batch.records import Skipped
from keyposes.errors import FormatError, SettingsError
from keyposes.io import READ_SUFFIXES
from keyposes.outputs import OUTPUT_SUFFIXES

__all__ = [
    "MOTION_SUFFIXES",
    "Found",
    "Skipped",
    "clean_temporary_files",
    "find_inputs",
    "input_files",
    "input_sha256",
    "linked_folder",
    "output_paths",
]

#: What a clip is named (the readers' suffixes; an ``.asf`` skeleton is read with its ``.amc``).
MOTION_SUFFIXES = tuple(s for s in READ_SUFFIXES if s != ".asf")
#: Files keyposes itself writes that carry a motion suffix (``extract --bvh``): never inputs.
OWN_OUTPUTS = tuple(s for s in OUTPUT_SUFFIXES if s.endswith(MOTION_SUFFIXES))
#: The temporary files of :mod:`keyposes.io._atomic` (``.NAME.XXXXXXXX.tmp``).
_TMP = re.compile(r"^\..+\.[A-Za-z0-9_]{6,}\.tmp$")


@dataclass(frozen=True)
class Found:
    """The clips to process (sorted, each once) and every path passed over, with its reason."""

    files: tuple[Path, ...]
    skipped: tuple[Skipped, ...]


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISFIFO, "a named pipe"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a device"),
        (stat.S_ISBLK, "a device"),
        (stat.S_ISDIR, "a directory"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _classify(p: Path) -> str | None:
    """Why ``p`` is not a clip to process, or None if it is one."""
    name = p.name.lower()
    if name.endswith(OWN_OUTPUTS):
        return "a keyposes output (rebuilt clip), not an input"
    if p.suffix.lower() not in MOTION_SUFFIXES:
        if p.suffix.lower() == ".asf":
            return "an ASF skeleton: read with the .amc files that use it"
        return f"unsupported suffix {p.suffix or '(none)'!r}; batch reads {', '.join(MOTION_SUFFIXES)}"
    try:
        st = p.stat()  # follows symlinks
    except FileNotFoundError:
        return "a dangling symlink" if p.is_symlink() else "no such file"
    except OSError as exc:
        return f"cannot be read: {exc.strerror}"
    if not stat.S_ISREG(st.st_mode):
        return f"{_kind(st.st_mode)}, not a regular file"
    if p.suffix.lower() == ".npz":
        from keyposes.io.amass import holds_no_motion  # the names of the archive's members, no more

        if holds_no_motion(p):
            return "an .npz without motion arrays (no poses: AMASS's shape.npz, or a body model)"
    return None


def find_inputs(paths: Iterable[str | os.PathLike[str]]) -> Found:
    """Every clip named or found under the folders named, and every path passed over.

    Folders are walked recursively (symlinked folders are not followed, so a link loop
    cannot make the walk endless); hidden files and folders (``.name``) are passed over
    silently, as are the ``.asf`` skeletons, which the ``.amc`` files read. Everything else
    that is not a regular ``.bvh``, ``.c3d`` or ``.amc`` file is listed in
    :attr:`Found.skipped` with its reason: dangling symlinks, directories or pipes named
    like clips, unsupported suffixes, keyposes' own ``*.rebuilt.bvh``, folders that cannot be
    listed (their ``OSError``, e.g. "Permission denied").

    Raises
    ------
    FileNotFoundError
        For a path given that does not exist at all (a user's typo: nothing is run).

    Examples
    --------
    >>> import keyposes as kp
    >>> found = find_inputs([kp.sample_path()])
    >>> [p.name for p in found.files], found.skipped
    (['02_01_walk.bvh'], ())
    """
    files: dict[Path, None] = {}
    skipped: list[Skipped] = []

    def consider(p: Path, named: bool) -> None:
        why = _classify(p)
        if why is None:
            files.setdefault(p, None)
        elif named or not why.startswith("an ASF"):
            skipped.append(Skipped(str(p), why))

    def unreadable(exc: OSError, top: Path) -> None:
        # os.walk passes over a folder it cannot list; say which, and why
        where = exc.filename if exc.filename is not None else top
        skipped.append(Skipped(os.fspath(where), f"cannot be read: {exc.strerror or exc}"))

    for given in map(Path, paths):
        if not given.exists() and not given.is_symlink():
            raise FileNotFoundError(2, "no such file or folder", str(given))
        if not given.is_dir():
            consider(given, named=True)
            continue
        for folder, dirs, names in os.walk(given, onerror=functools.partial(unreadable, top=given)):
            here = Path(folder)
            keep = []
            for d in sorted(dirs):
                if d.startswith("."):
                    continue
                if Path(d).suffix.lower() in MOTION_SUFFIXES:
                    skipped.append(Skipped(str(here / d), "a directory, not a regular file"))
                if (here / d).is_symlink():
                    skipped.append(Skipped(str(here / d), "a symlinked folder (not followed)"))
                    continue
                keep.append(d)
            dirs[:] = keep
            for n in sorted(names):
                if not n.startswith("."):
                    consider(here / n, named=False)
    ordered = tuple(sorted(files))
    return Found(ordered, tuple(sorted(skipped, key=lambda s: s.path)))


def input_files(path: Path, reading: Mapping[str, Any]) -> list[Path]:
    """The files a clip is read from: the clip, for an ``.amc`` its ``.asf`` skeleton, for an
    AMASS ``.npz`` the body model given (so a changed model is a changed input).

    Raises ``FormatError`` when an ``.amc`` has no skeleton beside it (and none is given).
    """
    if path.suffix.lower() == ".npz":
        model = reading.get("body_model")
        return [path] if model is None else [path, Path(model)]
    if path.suffix.lower() != ".amc":
        return [path]
    asf = reading.get("asf")
    if asf is None:
        from keyposes.io import _find_asf  # the reader's own pairing rule, so both agree

        asf = _find_asf(path)
    return [path, Path(asf)]


def input_sha256(files: Sequence[Path], chunk: int = 1 << 20) -> str:
    """SHA-256 of the files' contents, in order (name-independent: a renamed clip hashes the
    same; a changed skeleton changes the hash of every ``.amc`` read with it).

    Refuses (``FormatError``) anything that is not a regular file, before opening it.
    """
    h = hashlib.sha256()
    for f in files:
        try:
            st = f.stat()
        except OSError as exc:
            raise FormatError(f"cannot be read: {exc.strerror}", path=str(f)) from None
        if not stat.S_ISREG(st.st_mode):
            raise FormatError(f"{_kind(st.st_mode)}, not a regular file", path=str(f))
        with open(f, "rb") as fh:
            while block := fh.read(chunk):
                h.update(block)
        h.update(b"\0")  # a boundary between files, so [ab, c] and [a, bc] differ
    return h.hexdigest()


def _common_root(paths: Sequence[Path]) -> Path | None:
    if not paths:
        return None
    parents = [Path(os.path.abspath(p)).parent for p in paths]
    root = parents[0]
    for p in parents[1:]:
        while root not in (p, *p.parents):
            root = root.parent
    return root


def output_paths(files: Sequence[Path], out_dir: Path, previous: Mapping[str, str] | None = None) -> list[Path]:
    """Where each clip's record goes: unique over the run, decided once.

    ``out_dir/<folders below the inputs' common root>/<stem>.keys.json``; clips whose names
    would meet (``a.bvh`` and ``a.c3d``; ``A.bvh`` and ``a.bvh`` on a disk that ignores case)
    keep their suffix (``a.bvh.keys.json``), and a name still taken (``a.bvh.bvh`` wants
    ``a.bvh.keys.json`` too) gets ``~2``, ``~3``, ... before ``.keys.json``, in the order of
    the clips' paths. Names are compared case-folded.

    Parameters
    ----------
    files : sequence of Path
    out_dir : Path
    previous : mapping of str to str, optional
        An earlier run's decisions (its manifest's ``outputs``: absolute input path ->
        record path relative to ``out_dir``): those clips keep their names, and no other
        clip takes one of them.

    Returns
    -------
    list of Path, one per file
    """
    previous = dict(previous or {})
    root = _common_root(files)
    if root is None:
        return []
    keys = [os.path.abspath(p) for p in files]
    decided: list[str | None] = [previous.get(k) for k in keys]
    taken = {name.casefold() for name in previous.values()}
    rel = [Path(k).relative_to(root) for k in keys]
    wanted = {i: rel[i].with_suffix(".keys.json").as_posix() for i, d in enumerate(decided) if d is None}
    counts: dict[str, int] = {}
    for name in wanted.values():
        counts[name.casefold()] = counts.get(name.casefold(), 0) + 1
    for i, name in wanted.items():
        if counts[name.casefold()] == 1 and name.casefold() not in taken:
            decided[i] = name
            taken.add(name.casefold())
    for i in sorted((i for i in wanted if decided[i] is None), key=lambda i: keys[i]):
        base, k = rel[i].as_posix(), 2
        name = f"{base}.keys.json"
        while name.casefold() in taken:
            name, k = f"{base}~{k}.keys.json", k + 1
        decided[i] = name
        taken.add(name.casefold())
    return [out_dir / name for name in decided if name is not None]


def linked_folder(out_dir: Path, record: Path) -> Path | None:
    """The first folder between ``out_dir`` and ``record`` that is a symbolic link, or None.

    A record is only ever written inside ``out_dir``: a link there would send it elsewhere.
    """
    here = out_dir
    for part in record.relative_to(out_dir).parts[:-1]:
        here = here / part
        try:
            if stat.S_ISLNK(os.lstat(here).st_mode):
                return here
        except FileNotFoundError:
            return None  # made by the write, as a real folder
        except OSError:
            return None
    return None


def clean_temporary_files(out_dir: Path) -> list[Path]:
    """Remove the ``.NAME.XXXX.tmp`` files an interrupted atomic write left under ``out_dir``.

    Only names of that exact pattern are removed; returns them.
    """
    removed = []
    for folder, _dirs, names in os.walk(out_dir):
        for n in names:
            if _TMP.match(n):
                p = Path(folder) / n
                try:
                    p.unlink()
                except FileNotFoundError:
                    continue
                removed.append(p)
    return sorted(removed)


# ---------------------------------------------------------------- the manifest
MANIFEST = "manifest.json"
#: Files of a batch run in its output folder (besides the records ``*.keys.json``).
RUN_FILES = (MANIFEST, "records.jsonl", "summary.json", "summary.csv")


def settings_hash(identity: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a run's identity (settings, reading options, version)."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def read_manifest(out_dir: Path) -> dict[str, Any] | None:
    """The manifest of the run in ``out_dir``, or None when there is none."""
    p = out_dir / MANIFEST
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise SettingsError(f"{p}: cannot be read as a manifest ({exc}); give another --out, or --overwrite") from None
    if not isinstance(data, dict) or "settings_sha256" not in data:
        raise SettingsError(f"{p}: not a keyposes batch manifest; give another --out, or --overwrite")
    return data


def previous_outputs(out_dir: Path) -> list[Path]:
    """keyposes' own files from an earlier run under ``out_dir`` (records and run files)."""
    found = [out_dir / n for n in RUN_FILES if (out_dir / n).exists()]
    found += sorted(out_dir.rglob("*.keys.json"))
    return found
