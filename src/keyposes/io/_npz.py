"""Safe reading of NumPy ``.npz`` archives: named arrays, never a pickle, never a blind allocation.

``np.load(path, allow_pickle=False)`` already refuses pickles, but it allocates whatever
shape an array's header declares before reading its data (a 1 kB member may declare 8 TB)
and its errors do not name the member. Here every member's header is read first
(:func:`numpy.lib.format.read_magic` and ``read_array_header_*``), its declared size checked
against the member's size in the archive, and only then is the array read with
``allow_pickle=False``. Errors are one-line :class:`~keyposes.errors.FormatError` naming
the file and the array.
"""

from __future__ import annotations

import io
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from numpy.lib import format as npy_format

from keyposes.errors import FormatError
from keyposes.io._text import read_regular_file

__all__ = ["NpzArchive", "open_npz"]

_ARCHIVE_ERRORS = (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError, RuntimeError, NotImplementedError)
_PICKLE_OPCODES = (b"\x80", b"(", b"}", b"]")  # protocol 2+ PROTO, protocol 0/1 MARK, dict, list


class NpzArchive:
    """The members of one ``.npz`` file, read one array at a time on request.

    Parameters
    ----------
    zf : zipfile.ZipFile
    path : str
        The file, for messages.
    """

    def __init__(self, zf: zipfile.ZipFile, path: str):
        self._zf = zf
        self.path = path
        self._members = {}
        for info in zf.infolist():
            name = info.filename
            if name.endswith(".npy"):
                self._members[name[:-4]] = info

    @property
    def names(self) -> tuple[str, ...]:
        """The array names, in archive order."""
        return tuple(self._members)

    def __contains__(self, name: str) -> bool:
        return name in self._members

    def error(self, message: str, name: str | None = None) -> FormatError:
        """A FormatError naming the file (and the array ``name``)."""
        return FormatError(f"array {name!r}: {message}" if name else message, path=self.path)

    def header(self, name: str) -> tuple[tuple[int, ...], np.dtype]:
        """Declared ``(shape, dtype)`` of array ``name``, without reading its data."""
        info = self._member(name)
        try:
            with self._zf.open(info) as fh:
                return self._read_header(fh, name, info)[:2]
        except FormatError:
            raise
        except _ARCHIVE_ERRORS as exc:
            raise self.error(f"cannot be read from the archive ({_why(exc)})", name) from None

    def array(self, name: str) -> np.ndarray:
        """Array ``name`` read with ``allow_pickle=False``, its declared size checked first.

        Raises
        ------
        FormatError
            The array is missing, is a pickled object array, declares more data than its
            member holds, or cannot be decoded.
        """
        info = self._member(name)
        try:
            with self._zf.open(info) as fh:
                shape, dtype, fortran = self._read_header(fh, name, info)
                count = int(np.prod(shape, dtype=np.int64)) if shape else 1
                data = fh.read(count * dtype.itemsize + 1)
        except FormatError:
            raise
        except _ARCHIVE_ERRORS as exc:
            raise self.error(f"cannot be read from the archive ({_why(exc)})", name) from None
        if len(data) != count * dtype.itemsize:
            raise self.error(
                f"declares {count * dtype.itemsize} bytes of data for shape {shape}, the archive holds {len(data)}",
                name,
            )
        a = np.frombuffer(data, dtype=dtype, count=count)
        return a.reshape(shape[::-1]).T if fortran else a.reshape(shape)

    def _member(self, name: str) -> zipfile.ZipInfo:
        info = self._members.get(name)
        if info is None:
            raise self.error("missing", name)
        return info

    def _read_header(self, fh, name: str, info: zipfile.ZipInfo):
        try:
            version = npy_format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = npy_format.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = npy_format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unknown .npy version {version}")
        except Exception as exc:  # noqa: BLE001 (numpy parses the header as a Python literal: its
            # tokenizer and parser raise ValueError, SyntaxError, TokenError, MemoryError on deep nesting, ...)
            raise self.error(f"is not a valid .npy array ({_why(exc)})", name) from None
        if dtype.hasobject:
            raise self.error("holds Python objects (a pickle), which keyposes never loads", name)
        if any(int(d) < 0 for d in shape):
            raise self.error(f"declares a negative shape {shape}", name)
        count = int(np.prod([int(d) for d in shape], dtype=object)) if shape else 1
        if count * dtype.itemsize > info.file_size:
            raise self.error(
                f"declares shape {shape} ({count * dtype.itemsize} bytes), more than its {info.file_size} "
                "bytes in the archive",
                name,
            )
        return tuple(int(d) for d in shape), dtype, bool(fortran)


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


@contextmanager
def open_npz(path, kind: str) -> Iterator[NpzArchive]:
    """Open ``path`` as an ``.npz`` archive (a zip of ``.npy`` members).

    Parameters
    ----------
    path : str or path-like
    kind : str
        What the file should be, for messages (``"an AMASS .npz file"``).

    Raises
    ------
    FormatError
        Not a regular file, a pickle, a single ``.npy`` array, or not a zip archive.
    """
    p = str(path)
    data = read_regular_file(p, kind)
    if data.startswith(b"\x93NUMPY"):
        raise FormatError(f"is a single .npy array, expected {kind} (a zip archive of named arrays)", path=p)
    if data[:1] in _PICKLE_OPCODES and not data.startswith(b"PK"):
        raise FormatError(f"looks like a Python pickle, which keyposes never loads; expected {kind}", path=p)
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except _ARCHIVE_ERRORS as exc:
        raise FormatError(f"is not an .npz (zip) archive ({_why(exc)}); expected {kind}", path=p) from None
    try:
        yield NpzArchive(zf, p)
    finally:
        zf.close()
