"""The command line: ``keyposes info|convert|extract|export|compare|contacts|plot|report|batch|demo``.

One small module per command: parse, build the settings, call the library, print or write.
Exit codes are mapped from exception types here, in :func:`main`: 0 on success, 1 for a bad
or missing input file or a refused output (``FormatError``, ``OSError``), 2 for a usage error
(argparse, ``SettingsError``). With ``--json`` stdout carries only JSON; messages and
progress go to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from collections.abc import Sequence

from keyposes.cli import batch, compare, contacts, convert, export, extract, info, plot, report
from keyposes.errors import FormatError, MissingExtraError, OutputError, SettingsError
from keyposes.versions import version

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_USAGE", "build_parser", "main"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_USAGE = 0, 1, 2
COMMANDS = (info, convert, extract, export, compare, contacts, plot, report, batch)


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors on one line (and exit code 2)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"keyposes: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="keyposes",
        description="Key frames from motion capture: the t-SNE characteristic curves of the paper, "
        "the methods it compares with, and an optimal selector.",
    )
    parser.add_argument("--version", action="version", version=f"keyposes {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for command in COMMANDS:
        command.add(sub)
    return parser


def _say(message: str) -> None:
    print(f"keyposes: {message}", file=sys.stderr)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Every warning a command lets through is one line on stderr, as its errors are."""
    print(f"keyposes: warning: {message}", file=sys.stderr if file is None else file)


def _lossless_stdout() -> None:
    """A path that is not UTF-8 (surrogate escapes) prints as its escapes (``\\udcff``), as
    stderr already does, instead of stopping the command with a ``UnicodeEncodeError``."""
    reconfigure = getattr(sys.stdout, "reconfigure", None)
    if reconfigure is not None and getattr(sys.stdout, "errors", "strict") == "strict":
        with contextlib.suppress(ValueError, OSError):  # a stream that cannot change now keeps its errors
            reconfigure(errors="backslashreplace")


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code (never raises for a user's mistake)."""
    _lossless_stdout()
    with warnings.catch_warnings():
        # keyposes' own warnings (UserWarning subclasses) are messages to the user: shown as
        # one line each, never raised, whatever filters the caller set up
        warnings.simplefilter("default", UserWarning)
        warnings.showwarning = _one_line_warning
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else [str(a) for a in argv])
    except SystemExit as exc:  # --help, --version and usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "bvh", False) and not getattr(args, "out", None):
        _say("error: --bvh needs --out DIR")
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except FormatError as exc:
        _say(f"error: {exc}")
        return EXIT_BAD_INPUT
    except SettingsError as exc:
        _say(f"error: {exc}")
        return EXIT_USAGE
    except BrokenPipeError:
        # the reader of stdout went away (e.g. `| head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except (OutputError, MissingExtraError) as exc:  # a refused output; an extra to install
        _say(f"error: {exc}")
        return EXIT_BAD_INPUT
    except OSError as exc:  # missing, unreadable or unwritable files and folders
        name = f"{exc.filename}: " if exc.filename is not None else ""
        _say(f"error: {name}{exc.strerror or exc}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _say("interrupted")
        return 130
