"""The one exception type for bad input."""

from __future__ import annotations

__all__ = ["FormatError"]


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
