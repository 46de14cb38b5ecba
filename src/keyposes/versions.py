"""Versions of keyposes and the libraries that shape its results, for reports and records."""

from __future__ import annotations

import platform
from importlib import metadata

__all__ = ["version", "versions"]

_PACKAGES = ("numpy", "scipy", "scikit-learn", "openTSNE", "numba", "matplotlib")


def version() -> str:
    """The installed keyposes version (written once, in ``pyproject.toml``), or ``"0+unknown"``
    for a source tree that was never installed.

    Examples
    --------
    >>> import keyposes
    >>> version() == keyposes.__version__
    True
    """
    try:
        return metadata.version("keyposes")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def versions() -> dict[str, str]:
    """``{name: version}`` of Python, keyposes and the numeric libraries installed."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in ("keyposes", *_PACKAGES):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
