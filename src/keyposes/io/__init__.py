"""Reading and writing motion files, dispatched on the file suffix.

``read`` knows ``.bvh``, ``.c3d``, ``.fbx`` (with the extra ``fbx``), ``.asf`` + ``.amc``
(ASF/AMC pairs) and ``.npz`` (AMASS); ``write``
writes BVH. Writes are atomic and never replace the file a clip was read from.
"""

from __future__ import annotations

import os
from pathlib import Path

from keyposes.errors import FormatError, OutputError, SettingsError
from keyposes.io.bvh import ExtraMotionWarning, TruncatedMotionWarning, read_bvh, write_bvh
from keyposes.io.c3d import read_c3d

__all__ = [
    "read",
    "read_all",
    "write",
    "read_bvh",
    "write_bvh",
    "read_c3d",
    "TruncatedMotionWarning",
    "ExtraMotionWarning",
    "READ_SUFFIXES",
]

READ_SUFFIXES = (".bvh", ".c3d", ".fbx", ".asf", ".amc", ".npz")


def read(path, *, amc=None, asf=None, length_unit=None, allow_truncated: bool = False, body_model=None, take=None):
    """Read a motion file into a :class:`~keyposes.motion.Motion`.

    Parameters
    ----------
    path : str or path-like
        ``.bvh``, ``.c3d``, ``.fbx``, ``.asf`` (give the motion as ``amc=``) or ``.amc`` (the
        skeleton is looked for beside it: ``01_01.amc`` -> ``01.asf``, the CMU naming,
        then ``01_01.asf``, then the only ``.asf`` in the folder). Suffixes are matched
        case-insensitively.
    amc : str or path-like, optional
        The ``.amc`` motion, when ``path`` is an ``.asf`` skeleton.
    asf : str or path-like, optional
        The ``.asf`` skeleton, when ``path`` is an ``.amc`` motion (default: found beside it).
        Ignored for other files, so one ``asf`` can be given for a list of mixed files.
    length_unit : str or float, optional
        A key of :data:`keyposes.units.UNITS` or centimetres per file unit; detected
        when omitted.
    allow_truncated : bool, default False
        BVH only: read a file with fewer motion lines than declared, with a
        :class:`TruncatedMotionWarning`.
    body_model : str, path-like or BodyModel, optional
        AMASS ``.npz`` only: the user's SMPL-family model file, which gives the bones their
        lengths (:func:`keyposes.io.amass.read_amass`). Ignored for other files.
    take : str, optional
        FBX only: the take (animation stack) to read, by name; default: the longest take
        that animates the skeleton. Ignored for other files.

    Returns
    -------
    Motion

    Raises
    ------
    FormatError
        For an unknown suffix, a missing companion file, or malformed content.

    Examples
    --------
    >>> import keyposes as kp
    >>> motion = kp.read(kp.sample_path())
    >>> motion.n_frames, motion.skeleton.n_joints, motion.length_unit
    (344, 31, 'cmu')
    """
    path = Path(os.fspath(path))
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        return read_bvh(path, length_unit=length_unit, allow_truncated=allow_truncated)
    if suffix == ".c3d":
        return read_c3d(path, length_unit=length_unit, allow_truncated=allow_truncated)
    if suffix == ".npz":
        from keyposes.io.amass import read_amass  # imported when needed: another module's reader

        return read_amass(path, body_model=body_model, length_unit=length_unit)
    if suffix == ".fbx":
        from keyposes.io.fbx import read_fbx  # imported when needed: its engine is an optional extra

        return read_fbx(path, take=take, length_unit=length_unit)
    if suffix == ".asf":
        if amc is None:
            raise FormatError(
                "an .asf file holds only the skeleton: give its .amc motion file too "
                "(keyposes: FILE.amc with --asf SKELETON.asf; Python: read(asf, amc=...))",
                path=str(path),
            )
        return _read_asfamc(path, Path(os.fspath(amc)), length_unit)
    if suffix == ".amc" and asf is not None:
        return _read_asfamc(Path(os.fspath(asf)), path, length_unit)
    if suffix == ".amc":
        asf = Path(os.fspath(amc)) if amc is not None and Path(os.fspath(amc)).suffix.lower() == ".asf" else None
        return _read_asfamc(asf or _find_asf(path), path, length_unit)
    raise FormatError(
        f"unknown file type {path.suffix or '(no suffix)'!r}; expected one of {', '.join(READ_SUFFIXES)}",
        path=str(path),
    )


def read_all(paths, *, asf=None, **options) -> list:
    """Read every file of ``paths``, pairing an ``.asf`` among them with the ``.amc`` files.

    ``read_all(["01.asf", "01_01.amc", "01_02.amc"])`` reads the two motions with that
    skeleton (as ``keyposes info 01.asf 01_01.amc`` does); every file is read before any is
    returned, so a bad file late in a list fails fast.

    Parameters
    ----------
    paths : sequence of str or path-like
    asf : str or path-like, optional
        The skeleton of the ``.amc`` files (default: an ``.asf`` in ``paths``, else the one
        beside each ``.amc``).
    **options
        ``length_unit``, ``allow_truncated``, ``body_model``, ``take``: as :func:`read`.

    Returns
    -------
    list of Motion
        One per motion file (an ``.asf`` given beside ``.amc`` files is not one).

    Raises
    ------
    SettingsError
        For several ``.asf`` files beside ``.amc`` files and no ``asf``.

    Examples
    --------
    >>> import keyposes as kp
    >>> [m.n_frames for m in kp.io.read_all([kp.sample_path(), kp.sample_path()])]
    [344, 344]
    """
    paths = [Path(os.fspath(p)) for p in paths]
    asfs = [p for p in paths if p.suffix.lower() == ".asf"]
    if asfs and asf is None and any(p.suffix.lower() == ".amc" for p in paths):
        if len(asfs) > 1:
            raise SettingsError("give one .asf skeleton for the .amc files (or --asf SKELETON)")
        asf = asfs[0]
        paths = [p for p in paths if p not in asfs]
    return [read(p, asf=asf, **options) for p in paths]


def _find_asf(amc: Path) -> Path:
    """The skeleton of an ``.amc`` file, found beside it."""
    folder = amc.parent
    stem = amc.stem
    candidates = []
    if "_" in stem:
        candidates.append(stem.rsplit("_", 1)[0])  # CMU: 01_01.amc -> 01.asf
    candidates.append(stem)
    for name in candidates:
        for suffix in (".asf", ".ASF"):
            asf = folder / (name + suffix)
            if asf.is_file():
                return asf
    others = sorted(p for p in folder.glob("*") if p.suffix.lower() == ".asf") if folder.is_dir() else []
    if len(others) == 1:
        return others[0]
    tried = " or ".join(f"{n}.asf" for n in candidates)
    found = f"; the folder holds {len(others)} .asf files, so none can be chosen" if others else ""
    raise FormatError(
        f"no skeleton for this .amc: looked for {tried} in {folder}{found}; "
        "name it (keyposes: --asf SKELETON.asf; Python: read(asf, amc=...))",
        path=str(amc),
    )


def _read_asfamc(asf: Path, amc: Path, length_unit):
    from keyposes.io.asfamc import read_asfamc  # imported when needed: another module's reader

    return read_asfamc(asf, amc, length_unit=length_unit)


def write(motion, path) -> Path:
    """Write ``motion`` to ``path`` as BVH (the only format written), atomically.

    Parameters
    ----------
    motion : Motion
        A clip with a skeleton.
    path : str or path-like
        Target ``.bvh`` file; never ``motion.source``.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        For a suffix other than ``.bvh`` or a target that is the input file.

    Examples
    --------
    >>> import tempfile, pathlib, keyposes as kp
    >>> motion = kp.read(kp.sample_path())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = kp.write(motion, pathlib.Path(tmp) / "copy.bvh")
    ...     kp.read(out).n_frames
    344
    """
    path = Path(os.fspath(path))
    if path.suffix.lower() != ".bvh":
        raise OutputError(
            f"can only write BVH; give the output a .bvh suffix (got {path.suffix or 'none'!r})",
            path=str(path),
        )
    return write_bvh(motion, path)
