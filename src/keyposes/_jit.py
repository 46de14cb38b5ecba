"""numba's ``njit`` with an on-disk cache where one can be written, and without it elsewhere.

``@numba.njit(cache=True)`` raises at import when numba finds no writable cache location
(a read-only install used by another user with no home directory, say), which would make
every ``import keyposes.selection`` fail. Compiling without the cache only costs the first
call its compile time.
"""

from __future__ import annotations

import numba

__all__ = ["njit"]


def njit(*args, **options):
    """``numba.njit(cache=True, **options)``, falling back to ``cache=False``.

    Use as ``@njit`` or ``@njit(fastmath=True)``.
    """

    def decorate(fn):
        try:
            return numba.njit(cache=True, **options)(fn)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return numba.njit(cache=False, **options)(fn)

    if len(args) == 1 and callable(args[0]) and not options:
        return decorate(args[0])
    return decorate
