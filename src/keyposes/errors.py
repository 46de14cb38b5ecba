"""The exception types, one per kind of failure (the CLI maps each to an exit code).

- :class:`FormatError` (``ValueError``): an input file that cannot be read (exit 1).
- :class:`SettingsError` (``ValueError``): settings that cannot work, alone or for this clip
  (exit 2, a usage error).
- :class:`OutputError` (``OSError``): an output refused before anything is written, e.g. the
  input file itself or a folder given as the target (exit 1).
- :class:`MissingExtraError` (``ImportError``): an optional part is not installed; the
  message names the extra to install (exit 1).
"""

from __future__ import annotations

__all__ = ["CapNotCertifiedWarning", "FormatError", "MissingExtraError", "OutputError", "SettingsError"]


class FormatError(ValueError):
    """A file that cannot be read: says which file, which line, and what was expected.

    Parameters
    ----------
    message : str
        What is wrong and what was expected, e.g. ``"expected 96 values, found 95"``.
    path : str or None
        The file. ``None`` for in-memory input.
    line : int or None
        1-based line number (for binary formats: ``None``, and ``message`` names the byte
        offset or record instead).

    Examples
    --------
    >>> str(FormatError("expected 96 values, found 95", path="walk.bvh", line=12))
    'walk.bvh:12: expected 96 values, found 95'
    """

    def __init__(self, message: str, *, path: str | None = None, line: int | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.path or "<input>"
        if self.line is not None:
            where = f"{where}:{self.line}"
        return f"{where}: {self.message}"

    def __reduce__(self):  # picklable across process pools
        return (_rebuild, (self.message, self.path, self.line))


def _rebuild(message, path, line):
    return FormatError(message, path=path, line=line)


class SettingsError(ValueError):
    """Settings that cannot work: an unknown name, a value out of range, or a budget the clip
    cannot meet. The message names the setting and what is allowed.

    Examples
    --------
    >>> isinstance(SettingsError("n_keys must be at least 2"), ValueError)
    True
    """


class OutputError(OSError):
    """An output the library refuses to write (nothing is written).

    Parameters
    ----------
    message : str
        Why, and what to do instead.
    path : str or None
        The refused target.

    Examples
    --------
    >>> str(OutputError("is a directory, expected a file path to write", path="out"))
    'out: is a directory, expected a file path to write'
    """

    def __init__(self, message: str, *, path: str | None = None):
        super().__init__(message)
        self.message = message
        self.filename = None if path is None else str(path)

    def __str__(self) -> str:
        return f"{self.filename}: {self.message}" if self.filename else self.message

    def __reduce__(self):
        return (OutputError, (self.message,), {"filename": self.filename})


class MissingExtraError(ImportError):
    """An optional dependency is missing: one line naming the extra that installs it.

    Examples
    --------
    >>> str(MissingExtraError("figures need matplotlib", extra="plot"))
    "figures need matplotlib: pip install 'keyposes[plot]'"
    """

    def __init__(self, message: str, *, extra: str):
        self.extra = extra
        super().__init__(f"{message}: pip install 'keyposes[{extra}]'")


class CapNotCertifiedWarning(UserWarning):
    """A ``max_segment`` run whose keys are the optimum over capped segments only: no proof
    that a longer segment could not do better (the CLI prints it as one line on stderr).

    Examples
    --------
    >>> issubclass(CapNotCertifiedWarning, UserWarning)
    True
    """
